#!/usr/bin/env bash
# The embedded default in real time: teleopd with its in-process emulated drives for S seconds,
# then cyclictest (rt-tests) for as long, same priority and period, as this machine's yardstick.
#
# Fails on what does not depend on the machine's speed or load: an unclean stop (except the one the
# drives make by design when this host stalled the cycle past their RPDO deadline or their SYNC
# monitor's timeout, shown by the wake-up latency or the skipped periods; reported, not failed),
# a heap allocation
# or a minor page fault in the cycle while running, missed feedback (the in-process drives answer
# within the cycle whatever the load), the tank below zero, and the friction reclaim of §V.
# Timing is reported, and fails only when teleopd's wake-up latency is absurd against what
# cyclictest saw in the same run: p99 more than 10x cyclictest's (and above 1 ms, so that two
# tiny figures do not make a large ratio). A loaded or slow machine moves both alike.
#   realtime_run.sh TELEOPD CONFIG [SECONDS]
set -euo pipefail
teleopd=$1
config=$2
seconds=${3:-10}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
deadline_ms=$(awk '/^safety:/{s=1} s && /drive_deadline_ms:/{print $2; exit}' "$config")
sync_timeout_ms=$(awk '/^canopen:/{s=1} s && /sync_timeout_ms:/{print $2; exit}' "$config")
rate_hz=$(awk '/^rate_hz:/{print $2; exit}' "$config")
"$teleopd" --config "$config" --duration "$seconds" --summary "$work/summary.json" --no-status-line 2>"$work/log" ||
  [ -s "$work/summary.json" ] || { echo "teleopd failed:"; cat "$work/log"; exit 1; }

# cyclictest as teleopd ran: SCHED_FIFO at the config's priority when teleopd got it (root).
cyclic=none
if command -v cyclictest >/dev/null; then
  priority=$(awk '/^realtime:/{r=1} r && /priority:/{print $2; exit}' "$config")
  args=(-m -i 1000 -D "$seconds" -q -h 20000 --histfile="$work/cyclictest.hist")
  if grep -q "realtime: SCHED_FIFO" "$work/log" || [ "$(id -u)" -ne 0 ]; then
    args+=()  # teleopd ran without real-time priority: so does cyclictest
  else
    args+=(-p "${priority:-80}")
  fi
  if cyclictest "${args[@]}" >/dev/null 2>"$work/cyclictest.err"; then cyclic=$work/cyclictest.hist
  else echo "cyclictest failed (timing not compared): $(head -c 300 "$work/cyclictest.err")"; fi
else
  echo "cyclictest not found (apt-get install rt-tests): timing not compared"
fi

/usr/bin/env python3 - "$work/summary.json" "$cyclic" "$seconds" "${deadline_ms:-0}" "${rate_hz:-1000}" \
  "${sync_timeout_ms:-0}" <<'PY'
import json, re, sys
s = json.load(open(sys.argv[1]))
problems = []
def expect(ok, what):
    if not ok:
        problems.append(what)
deadline_ms, rate_hz, sync_timeout_ms = float(sys.argv[4]), float(sys.argv[5]), float(sys.argv[6])
w = s["wakeup_latency"]
# The drives' RPDO deadline (EMCY 0x8250) or SYNC monitor (EMCY 0xFF01) tripped by a stall of
# this host, not of teleopd's making: the cycle woke that late, or skipped that many periods. The
# stop is what the design asks for; whichever of the two timeouts comes first takes it.
longest_gap_ms = max(w["max_us"] / 1000, (s["longest_overrun_periods"] + 1) * 1000 / rate_hz)
monitors = [("0x8250", deadline_ms, "RPDO deadline"), ("0xFF01", sync_timeout_ms, "SYNC monitor timeout")]
tripped = [(limit, name) for code, limit, name in monitors
           if limit > 0 and code in s["stop_cause"] and longest_gap_ms >= limit]
host_stall = bool(tripped)
if host_stall:
    print(f"the host stalled the cycle {longest_gap_ms:.1f} ms, past the drives' {tripped[0][0]:g} ms {tripped[0][1]}: "
          f"safe stop by design ({s['stop_cause']})")
else:
    expect(s["state"] == "stopped" and s["stop_cause"] == "shutdown", f"clean stop (got {s['state']}, {s['stop_cause']!r})")
expect(s["cycle_allocations_while_running"] == 0, f"no allocation in the cycle (got {s['cycle_allocations_while_running']})")
expect(s["cycle_minor_faults_while_running"] == 0, f"no minor fault in the cycle (got {s['cycle_minor_faults_while_running']})")
expect(s["missed_feedback"] == 0, f"no missed feedback (got {s['missed_feedback']})")
if not host_stall:  # a stopped run reclaims only what it dissipated before the stop
    expect(s["reclaim_ratio"] >= 0.9, f"reclaim >= 90 % (got {s['reclaim_ratio']})")
expect(s["tank_min_J"] >= 0.0, f"tank >= 0 (got {s['tank_min_J']})")
print(f"teleopd {s['duration_s']:.1f} s, {s['cycles']} cycles: wake-up latency p50 {w['p50_us']} us, p99 {w['p99_us']} us, "
      f"p99.9 {w['p99.9_us']} us, max {w['max_us']} us; overruns {s['overruns']}; cycle thread CPU {s['cycle_thread_cpu_s']:.3f} s; "
      f"peak RSS {s['peak_rss_kB']} kB; allocations {s['cycle_allocations_while_running']}, minor faults "
      f"{s['cycle_minor_faults_while_running']} in the cycle; reclaimed {100 * s['reclaim_ratio']:.1f} %")
if sys.argv[2] != "none":
    text = open(sys.argv[2]).read()
    bins = [(int(a), int(b)) for a, b in re.findall(r"^(\d+)\s+(\d+)\s*$", text, re.M)]
    over = sum(int(x) for x in re.findall(r"Histogram Overflows: (\d+)", text))
    total = sum(n for _, n in bins) + over
    def percentile(q):
        need, acc = q * total, 0
        for us, n in bins:
            acc += n
            if acc >= need:
                return us
        return float("inf")
    c99, c50 = percentile(0.99), percentile(0.5)
    cmax = max((us for us, n in bins if n > 0), default=0)
    ratio = w["p99_us"] / max(c99, 1)
    print(f"cyclictest {sys.argv[3]} s, same period and priority: p50 {c50} us, p99 {c99} us, max {cmax} us"
          f"{f' (+{over} over 20 ms)' if over else ''}; teleopd p99 / cyclictest p99 = {ratio:.2f} (fails above 10)")
    expect(not (ratio > 10 and w["p99_us"] > 1000), f"wake-up p99 within 10x cyclictest's (got {ratio:.1f}x)")
if problems:
    print("FAILED: " + "; ".join(problems))
    sys.exit(1)
PY
