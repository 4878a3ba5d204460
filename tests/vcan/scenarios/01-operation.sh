#!/bin/sh
# VCAN-RESULTS: operation-one-bus operation-two-bus   (declared: run-all fails a name without a result line)
# Scenario 1: teleop-vcan-sim and teleopd as separate processes, on one bus (vcan0) and on two
# (vcan0 + vcan1): start-up to operation enabled, VCAN_DURATION s running, clean stop. Checked:
# teleopd's exit status and --summary (state "stopped", stop_cause "shutdown"), and a candump
# capture (check-candump.awk: SYNC rate, every drive's TPDOs answering every SYNC, RPDO torques
# within limits, the boot/NMT/SDO sequence, the stop sequence).
# teleopd's own candump log of the one-bus run is kept for scenario 4. A run stopped by a stall of
# the VM past the drives' deadline (host_stalled, common.sh) is run again once, and the result
# says so.
. "$(dirname "$0")/common.sh"
need_teleop operation-one-bus operation-two-bus || exit 0
# TCG is not real time: the default minimum SYNC rate is lower in the VM.
if [ -n "${VCAN_IN_VM:-}" ]; then : "${VCAN_SYNC_RATE_MIN:=0.5}"; else : "${VCAN_SYNC_RATE_MIN:=0.9}"; fi
: "${VCAN_TPDO_MISS_MAX:=-1}"  # -1: report late answers, do not fail on them (TCG is not real-time)

operation() {  # operation CONFIG_NAME
  cfg=$1 name=operation-$1
  retried=""
  for attempt in 1 2; do
    dir=$(scenario_dir "$name")
    start_run "$cfg" "$dir" "$VCAN_DURATION"
    wait_daemon $((VCAN_DURATION + 90))
    end_run "$dir"
    # Once only, and only on teleopd's own measurement of the stall: a second one fails.
    [ "$attempt" -eq 1 ] && host_stalled "$dir/teleopd.log" "$(expect_value "$cfg" drive_deadline_ms)" || break
    retried="; run again once: $HOST_STALL"
    set_aside_stalled "$name" "$dir"
  done
  why=""
  if [ "$DAEMON_RC" -eq 124 ]; then why="teleopd still running 90 s after --duration $VCAN_DURATION; "
  elif [ "$DAEMON_RC" -ne 0 ]; then why="teleopd exit status $DAEMON_RC; "; fi
  if [ -f "$dir/summary.json" ]; then
    state=$(json_get "$dir/summary.json" state)
    cause=$(json_get "$dir/summary.json" stop_cause)
    cycles=$(json_get "$dir/summary.json" cycles)
    tank_min=$(json_get "$dir/summary.json" tank_min_J)
    overruns=$(json_get "$dir/summary.json" overruns)
    missed=$(json_get "$dir/summary.json" missed_feedback)
    wake99=$(grep '"wakeup_latency"' "$dir/summary.json" | sed 's/.*"p99_us": *\([0-9.e+]*\).*/\1/')
    echo "summary: state '$state', stop_cause '$cause', cycles '$cycles'"
    [ "$state" = stopped ] || why="${why}summary state '$state', expected 'stopped'; "
    [ "$cause" = shutdown ] || why="${why}summary stop_cause '$cause', expected 'shutdown'; "
  else
    why="${why}no summary written; "
  fi
  awk -v sync_rate_min="$VCAN_SYNC_RATE_MIN" -v tpdo_miss_max="$VCAN_TPDO_MISS_MAX" \
    -f "$VCAN_SCENARIOS/check-candump.awk" "$VCAN_CONFIGS/$cfg.expect" "$dir/capture.log" >"$dir/check.log" 2>&1
  cat "$dir/check.log"
  failed_checks=$(awk '$1 == "CHECK" && $3 == "FAIL" {printf "%s%s", sep, $2; sep = ", "}' "$dir/check.log")
  grep -q '^CHECK-END ' "$dir/check.log" || failed_checks="${failed_checks:+$failed_checks, }checker did not finish"
  [ -z "$failed_checks" ] || why="${why}capture checks failed: $failed_checks; "
  [ -f "$dir/teleopd-can.log" ] && [ -s "$dir/teleopd-can.log" ] || why="${why}teleopd wrote no candump log (telemetry.candump); "
  plant_checks "$dir"
  why="$why$PLANT_WHY"
  echo "plant: $PLANT_DETAIL"
  if [ -z "$why" ]; then
    [ "${VCAN_VERBOSE:-}" = 1 ] && show_run "$dir"
    sync_line=$(awk '$2 ~ /^sync\// {printf "%s%s", sep, substr($0, index($0, $4)); sep = "; "}' "$dir/check.log")
    result "$name" PASS "${cycles:-?} cycles, clean stop, tank min $tank_min J, wake-up p99 $wake99 us, $overruns overruns, $missed held samples; $PLANT_DETAIL; $sync_line$retried"
  else
    show_run "$dir"
    result "$name" FAIL "${why%; }; ${PLANT_DETAIL:-no plant figures}$retried"
  fi
}

operation one-bus
operation two-bus
