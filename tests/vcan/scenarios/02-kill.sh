#!/bin/sh
# VCAN-RESULTS: kill-emulator kill-daemon   (declared: run-all fails a name without a result line)
# Scenario 2 (one-bus config):
#  kill-emulator: SIGKILL teleop-vcan-sim in operation. teleopd must go to safe stop (summary
#    stop_cause "feedback lost" or "drive failed") and zero the torques within its configured
#    timeout: (safety.max_missed_cycles + 1) periods for lost feedback, canopen.
#    drive_heartbeat_timeout_ms for a lost drive; + VCAN_SLACK_MS. Measured in the capture from
#    the emulator's last frame to the first RPDO1 after which every torque is zero.
#    A run that a stall of teleopd's vCPU stopped before the kill (host_stalled, common.sh) is run again once.
#  kill-daemon: SIGKILL teleopd in operation. Every emulated drive must stop its motor: first by
#    its RPDO deadline (EMCY 0x8250, safety.drive_deadline_ms after the last RPDO1, so within
#    master_heartbeat_ms + the deadline + VCAN_SLACK_MS of teleopd's last heartbeat), then its
#    heartbeat consumer reports too (EMCY 0x8130, within canopen.drive_consumer_timeout_ms +
#    VCAN_SLACK_MS, not before 0.8 of it). cangen keeps SYNC going (every 5 ms, from shortly before
#    the kill) so that the SYNC monitor (EMCY 0xFF01) does not act and the drives keep reporting:
#    their TPDO2 torque actual must be 0 and TPDO1 show the fault bit. Without cangen any EMCY
#    (0x8250, 0x8130 or 0xFF01) within the timeout passes and the motor checks are skipped.
. "$(dirname "$0")/common.sh"
need_teleop kill-emulator kill-daemon || exit 0
cfg=one-bus
rate=$(expect_value $cfg rate_hz)
missed=$(expect_value $cfg max_missed_cycles)
hb_timeout=$(expect_value $cfg drive_heartbeat_timeout_ms)
consumer=$(expect_value $cfg drive_consumer_timeout_ms)
deadline=$(expect_value $cfg drive_deadline_ms)
master_hb=$(expect_value $cfg master_heartbeat_ms)

# ---- kill the emulator -----------------------------------------------------------------------
name=kill-emulator
# kill_emulator_run: in operation, the emulator killed, until teleopd ends; 1 when it never got
# to operation.
kill_emulator_run() {
  dir=$(scenario_dir $name)
  start_run $cfg "$dir" $((VCAN_DURATION + 8))
  if ! wait_operation "$dir" 1 2; then
    end_run "$dir"; show_run "$dir"
    return 1
  fi
  sleep "$VCAN_DURATION"
  echo "killing teleop-vcan-sim (pid $SIM_PID) with SIGKILL"
  kill -KILL "$SIM_PID"; wait "$SIM_PID" 2>/dev/null; SIM_PID=""
  wait_daemon 60
  end_run "$dir"
}
retried="" reached=1
kill_emulator_run || reached=0
if [ "$reached" -eq 1 ] && host_stalled "$dir/teleopd.log" "$deadline"; then  # once, on teleopd's own measurement (common.sh)
  retried="; run again once: $HOST_STALL"
  set_aside_stalled "$name" "$dir"
  kill_emulator_run || reached=0
fi
if [ "$reached" -eq 0 ]; then
  result $name FAIL "never reached operation (no RPDO1 with controlword 0x0F from both drives)$retried"
else
  out=$(awk -v mode=device-lost -v drives="1 2" -v sensors=10 -v master=127 \
    -f "$VCAN_SCENARIOS/check-fault.awk" "$dir/capture.log")
  echo "$out"
  zero=$(echo "$out" | awk '$2 == "zero_ms" {print $3}')
  cause=$(json_get "$dir/summary.json" stop_cause 2>/dev/null)
  state=$(json_get "$dir/summary.json" state 2>/dev/null)
  echo "summary: state '$state', stop_cause '$cause'"
  case $cause in
    "feedback lost"*) limit=$(awk -v m="$missed" -v r="$rate" -v s="$VCAN_SLACK_MS" 'BEGIN{printf "%.0f", (m + 1) * 1000 / r + s}') ;;
    *) limit=$((hb_timeout + VCAN_SLACK_MS)) ;;
  esac
  why=""
  case $cause in "feedback lost"*|"drive failed"*) ;; *) why="stop_cause '$cause', expected 'feedback lost' or 'drive failed'; " ;; esac
  if [ "$zero" = none ] || [ -z "$zero" ]; then why="${why}torques never all zero after the emulator died; "
  elif ! awk -v z="$zero" -v l="$limit" 'BEGIN{exit !(z <= l)}'; then why="${why}torques zero only after $zero ms (limit $limit ms); "; fi
  if [ -z "$why" ]; then
    result $name PASS "safe stop ($cause), torques zero $zero ms after the emulator's last frame (limit $limit ms)$retried"
  else
    show_run "$dir"; result $name FAIL "${why%; }$retried"
  fi
fi

# ---- kill the daemon -------------------------------------------------------------------------
name=kill-daemon
dir=$(scenario_dir $name)
start_run $cfg "$dir" 120
if ! wait_operation "$dir" 1 2; then
  end_run "$dir"; show_run "$dir"
  result $name FAIL "never reached operation (no RPDO1 with controlword 0x0F from both drives)"
  exit 0
fi
sleep 1
# cangen keeps SYNC going once teleopd is gone (before, while teleopd runs, its SYNCs would be
# another master's, and teleopd safe-stops on them: safety.max_foreign_frames).
echo "killing teleopd (pid $DAEMON_PID) with SIGKILL"
kill -KILL "$DAEMON_PID"
cangen_pid=""
if need_tool cangen; then
  cangen "$IFACE0" -I 080 -L 0 -g 5 >/dev/null 2>&1 &
  cangen_pid=$!
  echo "cangen keeps SYNC going"
fi
wait "$DAEMON_PID" 2>/dev/null; DAEMON_PID=""
sleep $(( (consumer + VCAN_SLACK_MS) / 1000 + 2 ))
stop_pid "$cangen_pid"
end_run "$dir"
out=$(awk -v mode=master-lost -v drives="1 2" -v master=127 -f "$VCAN_SCENARIOS/check-fault.awk" "$dir/capture.log")
echo "$out"
limit=$((consumer + VCAN_SLACK_MS))
why="" detail=""
for node in 1 2; do
  set -- $(echo "$out" | awk -v n=$node '$2 == "emcy" && $3 == n {print $4, $5}')
  at=$1 code=${2:-}
  set -- $(echo "$out" | awk -v n=$node '$2 == "motor" && $3 == n {print $4, $5, $6}')
  tpdo2s=$1 torque=$2 faults=$3
  if [ "$at" = none ]; then why="${why}node $node sent no EMCY after teleopd died; "; continue; fi
  awk -v a="$at" -v l="$limit" 'BEGIN{exit !(a <= l)}' || why="${why}node $node EMCY $code only after $at ms (limit $limit ms); "
  if [ -n "$cangen_pid" ]; then
    # First the RPDO deadline (no RPDO1 since the kill), then the heartbeat consumer.
    [ "$code" = 0x8250 ] || why="${why}node $node first EMCY $code, expected 0x8250 (RPDO deadline); "
    dl_limit=$((master_hb + deadline + VCAN_SLACK_MS))
    awk -v a="$at" -v l="$dl_limit" 'BEGIN{exit !(a <= l)}' || why="${why}node $node EMCY 0x8250 only after $at ms (limit $dl_limit ms); "
    hb_at=$(echo "$out" | awk -v n=$node '$2 == "emcycode" && $3 == n && $4 == "0x8130" {print $5}')
    if [ -z "$hb_at" ]; then why="${why}node $node: no EMCY 0x8130 (heartbeat consumer) after the kill; "
    else
      awk -v a="$hb_at" -v l="$limit" 'BEGIN{exit !(a <= l)}' || why="${why}node $node EMCY 0x8130 only after $hb_at ms (limit $limit ms); "
      awk -v a="$hb_at" -v c="$consumer" 'BEGIN{exit !(a >= 0.8 * c)}' || why="${why}node $node EMCY 0x8130 after $hb_at ms: before its consumer time $consumer ms; "
    fi
    [ "$tpdo2s" -gt 0 ] && [ "$torque" -eq 0 ] || why="${why}node $node torque actual after the EMCY: largest $torque over $tpdo2s TPDO2s, expected 0; "
    [ "$faults" -gt 0 ] || why="${why}node $node statusword never showed the fault bit after the EMCY; "
    detail="${detail}node $node EMCY $code after $at ms, 0x8130 after ${hb_at:-?} ms; "
  else
    detail="${detail}node $node EMCY $code after $at ms; "
  fi
done
if [ -z "$why" ]; then
  result $name PASS "${detail}limit $limit ms${cangen_pid:+, torque actual 0, fault bit set}"
else
  show_run "$dir"; result $name FAIL "${why%; }"
fi
