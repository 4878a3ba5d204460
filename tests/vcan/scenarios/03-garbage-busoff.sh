#!/bin/sh
# VCAN-RESULTS: garbage-ignored bus-off-safe-stop   (declared: run-all fails a name without a result line)
# Scenario 3 (one-bus config), one teleopd run:
#  garbage-ignored: in operation, cansend injects frames that belong to nobody (unknown 11- and
#    29-bit ids, remote requests, an SDO response nobody asked for) and a malformed TPDO1 (wrong
#    size) of node 1. teleopd must stay in operation (RPDO1 with controlword 0x0F after them) and
#    count them: a summary counter whose key contains "ignored" must be >= the unknown frames.
#  bus-off-safe-stop: then cansend sends a bus-off error frame (CAN_ERR_BUSOFF): teleopd must go
#    to safe stop (stop_cause "bus-off") and zero the torques within VCAN_SLACK_MS.
#  A run that a stall of teleopd's vCPU stopped first (host_stalled, common.sh) is run again once.
. "$(dirname "$0")/common.sh"
need_teleop garbage-ignored bus-off-safe-stop || exit 0
need_tool cansend || { result garbage-ignored SKIP "cansend (can-utils) not installed"; result bus-off-safe-stop SKIP "cansend not installed"; exit 0; }
cfg=one-bus
name=garbage-ignored
deadline=$(expect_value $cfg drive_deadline_ms)
# garbage_run: the run, from start-up to the bus-off and teleopd's end.
garbage_run() {
  dir=$(scenario_dir $name)
  start_run $cfg "$dir" $((VCAN_DURATION + 10))
  if ! wait_operation "$dir" 1 2; then
    end_run "$dir"; show_run "$dir"
    result $name FAIL "never reached operation"
    result bus-off-safe-stop FAIL "never reached operation"
    exit 0
  fi
  sleep 1
  # Unknown to teleopd: ids outside every configured node's COB-IDs.
  unknown="123#DEADBEEF 7F0# 5F0#0102030405060708 1ABCDEF0#00 12345678#1122 123#R 3FF#R2 5BF#4300100000000000 7E5#01 0FF#FF"
  n_unknown=0
  for frame in $unknown; do
    cansend "$IFACE0" "$frame" || echo "cansend $frame failed"
    n_unknown=$((n_unknown + 1))
  done
  cansend "$IFACE0" 181#01 || true   # TPDO1 of node 1 with 1 byte instead of 6
  cansend "$IFACE0" 281#0102 || true # TPDO2 of node 1 with 2 bytes instead of 6
  sleep 1
  mark=$(wc -l <"$dir/capture.log")
  sleep 1
  enabled_after=$(tail -n +"$mark" "$dir/capture.log" | grep -c ' 20[12]#0F00')
  alive "$DAEMON_PID" && daemon_up=1 || daemon_up=0
  echo "after the garbage: teleopd running=$daemon_up, RPDO1s with 0x0F in the last second: $enabled_after"
  echo "injecting bus-off: cansend $IFACE0 20000040#0000000000000000"
  cansend "$IFACE0" 20000040#0000000000000000 || echo "cansend of the error frame failed"
  wait_daemon $((VCAN_DURATION + 70))
  end_run "$dir"
}
retried=""
garbage_run
if host_stalled "$dir/teleopd.log" "$deadline"; then  # once, on teleopd's own measurement (common.sh)
  retried="; run again once: $HOST_STALL"
  set_aside_stalled "$name" "$dir"
  garbage_run
fi
cat "$dir/summary.json" 2>/dev/null
counters=$(tr -d '\n' <"$dir/summary.json" 2>/dev/null | grep -o '"[A-Za-z_]*ignored[A-Za-z_]*"[[:space:]]*:[[:space:]]*[0-9]*' | tr -d '" ' | tr '\n' ' ')
ignored=$(echo "$counters" | tr ' ' '\n' | awk -F: 'NF == 2 && $2 + 0 > m {m = $2 + 0} END {print m + 0}')
why=""
[ "$daemon_up" -eq 1 ] || why="teleopd ended after the garbage; "
[ "$enabled_after" -gt 0 ] || why="${why}no RPDO1 with controlword 0x0F after the garbage (left operation); "
if [ -z "$counters" ]; then why="${why}summary has no *ignored* counter; "
elif [ "$ignored" -lt "$n_unknown" ]; then why="${why}counted $counters, expected >= $n_unknown; "; fi
if [ -z "$why" ]; then result $name PASS "$n_unknown unknown + 2 malformed frames: still in operation, counted ($counters)$retried"
else show_run "$dir"; result $name FAIL "${why%; }$retried"; fi

name=bus-off-safe-stop
out=$(awk -v mode=error-frame -v drives="1 2" -v sensors=10 -v master=127 -f "$VCAN_SCENARIOS/check-fault.awk" "$dir/capture.log")
echo "$out"
zero=$(echo "$out" | awk '$2 == "zero_ms" {print $3}')
disable=$(echo "$out" | awk '$2 == "disable_ms" {print $3}')
cause=$(json_get "$dir/summary.json" stop_cause 2>/dev/null)
why=""
echo "$out" | grep -q 'reference none' && why="the capture holds no error frame (was it sent?); "
case $cause in bus-off*) ;; *) why="${why}stop_cause '$cause', expected 'bus-off'; " ;; esac
if [ -z "$zero" ] || [ "$zero" = none ]; then why="${why}torques never all zero after the bus-off frame; "
elif ! awk -v z="$zero" -v l="$VCAN_SLACK_MS" 'BEGIN{exit !(z <= l)}'; then why="${why}torques zero only $zero ms after bus-off (limit $VCAN_SLACK_MS ms); "; fi
if [ -z "$why" ]; then result $name PASS "safe stop (bus-off): torques zero after $zero ms, disable after $disable ms$retried"
else
  # What the result line must carry (a CI log keeps its tail): did teleopd get the error frame, and
  # what did it say about its state around it.
  seen="teleopd counted $(json_get "$dir/summary.json" error_frames) error frames, $(json_get "$dir/summary.json" frames_dropped_on_receive) dropped unread; run $(json_get "$dir/summary.json" duration_s) s"
  said=$(grep -E 'bus-off|bus off|error frame|safe stop|safe_stop|-> safe|stopping' "$dir/teleopd.log" | head -n 3 | tr '\n' '|')
  show_run "$dir"
  result $name FAIL "${why}$seen; its log: ${said:-nothing on it}; error frame at $(echo "$out" | awk '$2 == "reference_ms" {print $3}') ms of the capture$retried"
fi
