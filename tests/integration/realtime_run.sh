#!/usr/bin/env bash
# The embedded default in real time: teleopd with its in-process emulated drives for S seconds.
# Checks the run's summary: a clean stop, no heap allocation and no minor page fault in the cycle
# while running, no missed feedback, and the friction reclaim of §V. Prints the timing figures
# (they are measurements of this machine, not pass/fail criteria).
#   realtime_run.sh TELEOPD CONFIG [SECONDS]
set -euo pipefail
teleopd=$1
config=$2
seconds=${3:-10}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$teleopd" --config "$config" --duration "$seconds" --summary "$work/summary.json" --no-status-line 2>"$work/log" ||
  { echo "teleopd failed:"; cat "$work/log"; exit 1; }
/usr/bin/env python3 - "$work/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
problems = []
def expect(ok, what):
    if not ok:
        problems.append(what)
expect(s["state"] == "stopped" and s["stop_cause"] == "shutdown", f"clean stop (got {s['state']}, {s['stop_cause']!r})")
expect(s["cycle_allocations_while_running"] == 0, f"no allocation in the cycle (got {s['cycle_allocations_while_running']})")
expect(s["cycle_minor_faults_while_running"] == 0, f"no minor fault in the cycle (got {s['cycle_minor_faults_while_running']})")
expect(s["missed_feedback"] == 0, f"no missed feedback (got {s['missed_feedback']})")
expect(s["reclaim_ratio"] >= 0.9, f"reclaim >= 90 % (got {s['reclaim_ratio']})")
expect(s["tank_min_J"] >= 0.0, f"tank >= 0 (got {s['tank_min_J']})")
w = s["wakeup_latency"]
print(f"{s['duration_s']:.1f} s, {s['cycles']} cycles: wake-up latency p50 {w['p50_us']} us, p99 {w['p99_us']} us, "
      f"p99.9 {w['p99.9_us']} us, max {w['max_us']} us; overruns {s['overruns']}; cycle thread CPU {s['cycle_thread_cpu_s']:.3f} s; "
      f"peak RSS {s['peak_rss_kB']} kB; allocations {s['cycle_allocations_while_running']}, minor faults "
      f"{s['cycle_minor_faults_while_running']} in the cycle; reclaimed {100 * s['reclaim_ratio']:.1f} %")
if problems:
    print("FAILED: " + "; ".join(problems))
    sys.exit(1)
PY
