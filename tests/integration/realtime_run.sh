#!/usr/bin/env bash
# The embedded default in real time: teleopd with its in-process emulated drives for S seconds,
# then cyclictest (rt-tests) for as long, same priority and period, as this machine's yardstick.
# Then two shorter runs that show the stall attribution can tell whose a stall was:
#   - teleopd stalls itself 30 ms (TELEOPD_TEST_STALL, asleep as on a lock): the checks must fail
#     it as teleopd's own, whatever stopped the drives;
#   - the host stalls it 30 ms (fifo_hog: a busy SCHED_FIFO thread of higher priority on the
#     cycle's CPU; root only): the checks must pass it as the host's, with its run delay printed.
#
# Fails on what does not depend on the machine's speed or load: a stall of teleopd's own of 5 ms or
# more (its CPU time, or blocking outside its intended waits: stall_account.hpp); an unclean stop,
# except the one the drives make by design when the HOST stalled the cycle past their RPDO deadline
# or SYNC monitor, shown by the stall accounting (run delay, or woken late from a wait); a heap
# allocation or a minor page fault in the cycle while running; missed feedback (the in-process
# drives answer within the cycle whatever the load); the tank below zero; energy created or reclaim
# beyond the plant's dissipation (the emulator's truth) by more than 1 mJ; and, after a clean run,
# the friction reclaim of §V. Timing is reported, and fails only when teleopd's wake-up latency is
# absurd against cyclictest's in the same run: p99 more than 10x (and above 1 ms).
#   realtime_run.sh TELEOPD FIFO_HOG CONFIG [SECONDS]
set -euo pipefail
teleopd=$1
hog=$2
config=$3
seconds=${4:-10}
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
deadline_ms=$(awk '/^safety:/{s=1} s && /drive_deadline_ms:/{print $2; exit}' "$config")
sync_timeout_ms=$(awk '/^canopen:/{s=1} s && /sync_timeout_ms:/{print $2; exit}' "$config")
rate_hz=$(awk '/^rate_hz:/{print $2; exit}' "$config")

# run NAME CONFIG SECONDS: teleopd's summary in $work/NAME.json, its log in $work/NAME.log.
run() {
  "$teleopd" --config "$2" --duration "$3" --summary "$work/$1.json" --no-status-line 2>"$work/$1.log" ||
    [ -s "$work/$1.json" ] || { echo "teleopd ($1) failed:"; cat "$work/$1.log"; exit 1; }
}

# check NAME CYCLICTEST_HIST|none: the verdict on one run; prints it, exits 1 on a failure.
check() {
  /usr/bin/env python3 - "$work/$1.json" "$2" "$seconds" "${deadline_ms:-0}" "${rate_hz:-1000}" \
    "${sync_timeout_ms:-0}" "$1" <<'PY'
import json, re, sys
s = json.load(open(sys.argv[1]))
name = sys.argv[7]
problems = []
def expect(ok, what):
    if not ok:
        problems.append(what)
deadline_ms, rate_hz, sync_timeout_ms = float(sys.argv[4]), float(sys.argv[5]), float(sys.argv[6])
SELF_STALL_LIMIT_MS = 5.0  # 50 periods of the cycle's own time at 1 kHz: never a host's doing
st = s["stalls"]
own, host = st["longest_teleopd"], st["longest_host"]
def evidence(x):
    return (f"{x['length_ms']:.1f} ms: teleopd {x['teleopd_ms']:.1f} ms (cpu {x['cpu_ms']:.1f}), host {x['host_ms']:.1f} ms "
            f"(run delay {x['run_delay_ms']:.1f}, woken late {x['woken_late_ms']:.1f}); "
            f"{x['voluntary_switches']} voluntary, {x['involuntary_switches']} involuntary switches")
expect(own["length_ms"] < SELF_STALL_LIMIT_MS,
       f"no stall of teleopd's own of {SELF_STALL_LIMIT_MS:g} ms or more (got {st['teleopd']} stalls, longest {evidence(own)})")
# The drives' RPDO deadline (EMCY 0x8250) or SYNC monitor (EMCY 0xFF01) tripped by a stall that the
# evidence says was the host's, as long as the monitor: the stop is what the design asks for.
monitors = [("0x8250", deadline_ms, "RPDO deadline"), ("0xFF01", sync_timeout_ms, "SYNC monitor timeout")]
tripped = [(limit, what) for code, limit, what in monitors
           if limit > 0 and code in s["stop_cause"] and host["length_ms"] >= limit]
host_stall = bool(tripped) and own["length_ms"] < SELF_STALL_LIMIT_MS
if host_stall:
    print(f"{name}: the host stalled the cycle {evidence(host)}; past the drives' {tripped[0][0]:g} ms "
          f"{tripped[0][1]}: safe stop by design ({s['stop_cause']})")
else:
    expect(s["state"] == "stopped" and s["stop_cause"] == "shutdown", f"clean stop (got {s['state']}, {s['stop_cause']!r})")
expect(s["cycle_allocations_while_running"] == 0, f"no allocation in the cycle (got {s['cycle_allocations_while_running']})")
expect(s["cycle_minor_faults_while_running"] == 0, f"no minor fault in the cycle (got {s['cycle_minor_faults_while_running']})")
expect(s["missed_feedback"] == 0, f"no missed feedback (got {s['missed_feedback']})")
expect(s["tank_min_J"] >= 0.0, f"tank >= 0 (got {s['tank_min_J']})")
# Plant truth, stopped or not: reclaimed never ahead of the friction the plant dissipated, and no
# energy delivered beyond what the tank held at the start (teleop-sim's energy_created_J).
expect(s["max_reclaim_excess_J"] <= 1e-3, f"reclaimed <= dissipated + 1 mJ (got excess {s['max_reclaim_excess_J']} J)")
expect(s["energy_created_J"] <= 1e-3, f"energy created <= 1 mJ (got {s['energy_created_J']} J)")
if not host_stall and name == "run":  # a stopped run reclaims only what it dissipated before the stop
    expect(s["reclaim_ratio"] >= 0.9, f"reclaim >= 90 % (got {s['reclaim_ratio']})")
w = s["wakeup_latency"]
print(f"{name}: teleopd {s['duration_s']:.1f} s, {s['cycles']} cycles: wake-up latency p50 {w['p50_us']} us, p99 {w['p99_us']} us, "
      f"p99.9 {w['p99.9_us']} us, max {w['max_us']} us; overruns {s['overruns']}; stalls host {st['host']} (longest "
      f"{host['length_ms']:.1f} ms), teleopd {st['teleopd']} (longest {own['length_ms']:.1f} ms); cycle thread CPU "
      f"{s['cycle_thread_cpu_s']:.3f} s; peak RSS {s['peak_rss_kB']} kB; allocations {s['cycle_allocations_while_running']}, "
      f"minor faults {s['cycle_minor_faults_while_running']} in the cycle; reclaimed {100 * s['reclaim_ratio']:.1f} %, "
      f"energy created {s['energy_created_J']:.4f} J")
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
    print(f"{name}: FAILED: " + "; ".join(problems))
    sys.exit(1)
PY
}

run run "$config" "$seconds"
# cyclictest as teleopd ran: SCHED_FIFO at the config's priority when teleopd got it (root).
cyclic=none
if command -v cyclictest >/dev/null; then
  priority=$(awk '/^realtime:/{r=1} r && /priority:/{print $2; exit}' "$config")
  args=(-m -i 1000 -D "$seconds" -q -h 20000 --histfile="$work/cyclictest.hist")
  if grep -q "realtime: SCHED_FIFO" "$work/run.log" || [ "$(id -u)" -ne 0 ]; then
    args+=()  # teleopd ran without real-time priority: so does cyclictest
  else
    args+=(-p "${priority:-80}")
  fi
  if cyclictest "${args[@]}" >/dev/null 2>"$work/cyclictest.err"; then cyclic=$work/cyclictest.hist
  else echo "cyclictest failed (timing not compared): $(head -c 300 "$work/cyclictest.err")"; fi
else
  echo "cyclictest not found (apt-get install rt-tests): timing not compared"
fi
failed=0
check run "$cyclic" || failed=1

# A stall of teleopd's own: the checks must fail it, and say it was teleopd's.
TELEOPD_TEST_STALL=30@1 run own-stall "$config" 3
if out=$(check own-stall none); then
  echo "$out"; echo "FAILED: a 30 ms stall made inside teleopd (TELEOPD_TEST_STALL) passed the checks"; failed=1
elif ! grep -q "no stall of teleopd's own" <<<"$out"; then
  echo "$out"; echo "FAILED: the 30 ms stall made inside teleopd failed, but not as teleopd's own"; failed=1
else
  echo "own-stall (positive control): failed as it must: $(grep -o "got [0-9]* stalls, longest [^)]*)" <<<"$out" | head -1)"
fi

# A stall of the host's: a SCHED_FIFO thread above the cycle's priority, busy on the cycle's CPU.
if [ "$(id -u)" -ne 0 ] || [ "$(nproc)" -lt 2 ]; then
  echo "host-stall: skipped (needs root for SCHED_FIFO and two CPUs)"
else
  sed 's/^\(  cpu:\) .*/\1 1/' "$config" >"$work/pinned.yaml"
  "$hog" 1 99 30 1500 >"$work/hog.log" 2>&1 &
  run host-stall "$work/pinned.yaml" 3
  wait
  cat "$work/hog.log"
  if ! check host-stall none; then
    failed=1
  elif ! python3 -c "import json,sys; h=json.load(open(sys.argv[1]))['stalls']['longest_host']; sys.exit(not (h['length_ms'] >= 25 and h['run_delay_ms'] >= 25))" "$work/host-stall.json"; then
    echo "FAILED: host-stall: the 30 ms of a higher-priority thread on the cycle's CPU were not seen as run delay"
    grep -E "stall at|stats" "$work/host-stall.log" | head -5
    failed=1
  fi
fi
exit $failed
