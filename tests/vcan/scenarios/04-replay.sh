#!/bin/sh
# VCAN-RESULTS: replay   (declared: run-all fails a name without a result line)
# Scenario 4: canplayer replays teleopd's own candump-format log (telemetry.candump of scenario
# 1's one-bus run) onto a fresh vcan (VCAN_REPLAY_IFACE, which nobody else uses), and candump
# there must see exactly the same frames in the same order (ids, flags, data; not timestamps).
# VCAN_REPLAY_LOG=FILE replays another log (one interface); VCAN_REPLAY_LOG=generate records one
# with cangen first and reports as "replay-selftest" (tests the scenario, not teleopd).
. "$(dirname "$0")/common.sh"
name=replay
for tool in canplayer candump; do
  need_tool $tool || { result $name SKIP "$tool (can-utils) not installed"; exit 0; }
done
log=${VCAN_REPLAY_LOG:-$VCAN_WORK/operation-one-bus/teleopd-can.log}
if [ "$log" = generate ]; then
  name=replay-selftest
  need_tool cangen || { result $name SKIP "cangen not installed"; exit 0; }
  dir=$(scenario_dir $name)
  log=$dir/generated.log
  start_candump "$log" "$VCAN_REPLAY_IFACE"
  cangen "$VCAN_REPLAY_IFACE" -g 1 -n 2000 -e -R 2>/dev/null || cangen "$VCAN_REPLAY_IFACE" -g 1 -n 2000
  cangen "$VCAN_REPLAY_IFACE" -g 1 -n 500
  sleep 0.3
  stop_candump
  echo "generated $(wc -l <"$log") frames with cangen"
  [ -s "$log" ] || { show "$log.err" "candump stderr"; result $name FAIL "candump recorded nothing of cangen's frames"; exit 0; }
fi
if [ ! -s "$log" ]; then
  if need_bin teleopd >/dev/null; then result $name FAIL "no teleopd candump log at $log (scenario 1 failed or did not run)"
  else result $name SKIP "teleopd not built: no candump log of its own to replay"; fi
  exit 0
fi
[ -n "${dir:-}" ] || dir=$(scenario_dir $name)
src_iface=$(awk 'NF >= 3 {print $2; exit}' "$log")
n_ifaces=$(awk 'NF >= 3 {print $2}' "$log" | sort -u | wc -l)
[ "$n_ifaces" -eq 1 ] || { result $name FAIL "$log names $n_ifaces interfaces, expected 1"; exit 0; }
# The log must be what canplayer reads: "(sec.usec) iface ID#DATA".
bad=$(awk 'NF != 3 || $1 !~ /^\([0-9]+\.[0-9]+\)$/ || $3 !~ /^[0-9A-F]+#([0-9A-F]*|R[0-9]?)$/ {n++} END {print n + 0}' "$log")
[ "$bad" -eq 0 ] || { awk 'NF != 3 || $1 !~ /^\([0-9]+\.[0-9]+\)$/ || $3 !~ /^[0-9A-F]+#([0-9A-F]*|R[0-9]?)$/' "$log" | head -5; result $name FAIL "$bad lines of $log are not in candump log format"; exit 0; }
start_candump "$dir/replayed.log" "$VCAN_REPLAY_IFACE"
echo "running: canplayer -I $log $VCAN_REPLAY_IFACE=$src_iface"
canplayer -I "$log" "$VCAN_REPLAY_IFACE=$src_iface" >"$dir/canplayer.log" 2>&1
rc=$?
sleep 0.5
stop_candump
awk '{print $3}' "$log" >"$dir/want"
awk '{print $3}' "$dir/replayed.log" >"$dir/got"
want=$(wc -l <"$dir/want")
got=$(wc -l <"$dir/got")
if [ "$rc" -ne 0 ]; then
  show "$dir/canplayer.log"; result $name FAIL "canplayer exit status $rc"
elif cmp -s "$dir/want" "$dir/got"; then
  result $name PASS "$want frames replayed from $(basename "$log") onto $VCAN_REPLAY_IFACE, candump saw the same $got"
else
  first=$(awk 'NR == FNR {w[FNR] = $0; n = FNR; next} {if (w[FNR] != $0) {print FNR ": logged " w[FNR] ", seen " $0; f = 1; exit}} END {if (!f && FNR < n) print FNR + 1 ": logged " w[FNR + 1] ", seen nothing"}' "$dir/want" "$dir/got")
  show "$dir/canplayer.log"
  result $name FAIL "logged $want frames, candump saw $got; first difference at frame $first"
fi
