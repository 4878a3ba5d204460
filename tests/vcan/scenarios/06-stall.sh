#!/bin/sh
# VCAN-RESULTS: stall-long stall-short stall-own   (declared: run-all fails a name without a result line)
# Scenario 6 (one-bus config): stalls of teleopd, by SIGSTOP and SIGCONT in operation
# (docs/design.md "Stalls"). teleop-vcan-sim polls every period with or without frames, so it sees
# the SYNCs missing, advances its plant in real time with the torques the drives hold, and each
# drive cuts its torque at its RPDO deadline (safety.drive_deadline_ms, written to 0x1400:05).
#  stall-long: SIGSTOP for ~100 ms, more than the deadline. Each drive: EMCY 0x8250 (RPDO
#    timeout), not before the deadline after its last RPDO1 and within the deadline +
#    VCAN_SLACK_MS; torque actual 0 and the fault bit afterwards (candump); the emulator logs the
#    fault as "RPDO timeout". teleopd, continued, safe-stops on it and does not crash: it runs to
#    --duration, its summary says state 'stopped' with a stop_cause naming 0x8250, exit status 1
#    (a safe stop that was not left). Tank minimum >= 0 (summary), and no energy created in the
#    plant (the emulator's own books, printed when it ends: plant_passivity, common.sh) beyond the
#    books' noise bound from the RPDO1 torques, a bound below the friction dissipated.
#  stall-short: SIGSTOP for a third of the deadline. What the drives must do follows from the gap
#    between RPDO1s the capture shows (TCG may stretch a stall): below the deadline they stay
#    enabled and teleopd runs to a clean stop; past the deadline + 1 ms they stop as above. The
#    plant and tank checks apply either way.
#  stall-own: teleopd stalls itself (TELEOPD_TEST_STALL, a test hook: its cycle asleep for twice
#    the deadline, 1 s into operation, as on a lock). The drives stop it as above; what this
#    checks is the evidence: teleopd's log gives the stall to teleopd, and the tier's excuse for a
#    stop by a host stall (host_stalled, common.sh) refuses it.
. "$(dirname "$0")/common.sh"
need_teleop stall-long stall-short stall-own || exit 0
cfg=one-bus
deadline=$(expect_value $cfg drive_deadline_ms)
[ -n "$deadline" ] || { result stall-long FAIL "no drive_deadline_ms in $cfg.expect"; result stall-short FAIL "no drive_deadline_ms"; result stall-own FAIL "no drive_deadline_ms"; exit 0; }

# stall NAME STALL_MS: one run with one stall; prints the result line.
stall() {
  name=$1 stall_ms=$2
  dir=$(scenario_dir "$name")
  start_run $cfg "$dir" $((VCAN_DURATION + 4))
  if ! wait_operation "$dir" 1 2; then
    end_run "$dir"; show_run "$dir"
    result "$name" FAIL "never reached operation (no RPDO1 with controlword 0x0F from both drives)"
    return
  fi
  sleep 1  # in motion
  secs=$(awk -v m="$stall_ms" 'BEGIN{printf "%.3f", m / 1000}')
  echo "stalling teleopd (pid $DAEMON_PID): SIGSTOP, ${stall_ms} ms, SIGCONT (RPDO deadline $deadline ms)"
  kill -STOP "$DAEMON_PID"
  sleep "$secs"
  kill -CONT "$DAEMON_PID"
  sleep 1
  crashed=""
  alive "$DAEMON_PID" || crashed="teleopd ended right after the stall; "
  wait_daemon $((VCAN_DURATION + 90))
  rc=$DAEMON_RC
  end_run "$dir"  # the emulator prints its plant's books as it ends
  conf=$dir/teleopd.yaml
  sigma=$(sed -n 's/.*encoder: {quantization_step: *\([0-9.e+-]*\), *noise_sigma: *\([0-9.e+-]*\)}.*/\1 \2/p' "$conf" | head -n1)
  rated=$(sed -n 's/.*rated_torque_mnm: *\([0-9.e+]*\).*/\1/p' "$conf" | head -n1)
  # sqrt by Newton's method: busybox awk may lack math support.
  sigma_e=$(echo "$sigma" | awk '{x = $2 * $2 + $1 * $1 / 12; r = 1; for (k = 0; k < 60; k++) r = (r + x / r) / 2; printf "%.9g", r}')
  n_per_mille=$(awk -v r="$rated" 'BEGIN{printf "%.9g", r * 1e-6}')
  out=$(awk -v drives="1 2" -v sigma_e="$sigma_e" -v n_per_mille="$n_per_mille" -f "$VCAN_SCENARIOS/check-stall.awk" "$dir/capture.log")
  echo "$out"
  why=$crashed
  state=$(json_get "$dir/summary.json" state 2>/dev/null)
  cause=$(json_get "$dir/summary.json" stop_cause 2>/dev/null)
  tank_min=$(json_get "$dir/summary.json" tank_min_J 2>/dev/null)
  echo "summary: state '$state', stop_cause '$cause', tank min '$tank_min' J, exit status $rc"
  [ -f "$dir/summary.json" ] || why="${why}no summary written; "
  [ "$state" = stopped ] || why="${why}summary state '$state', expected 'stopped'; "
  if [ -n "$tank_min" ]; then
    awk -v m="$tank_min" 'BEGIN{exit !(m >= 0)}' || why="${why}tank minimum $tank_min J below zero; "
  else
    why="${why}no tank_min_J in the summary; "
  fi
  # What the drives had to do: by the gap between RPDO1s each of them saw.
  expect_stop=0 detail=""
  for node in 1 2; do
    set -- $(echo "$out" | awk -v n=$node '$2 == "rpdo_gap" && $3 == n {print $4}')
    gap=${1:-none}
    set -- $(echo "$out" | awk -v n=$node '$2 == "emcy" && $3 == n {print $4, $5}')
    code=${1:-none} at=${2:-}
    set -- $(echo "$out" | awk -v n=$node '$2 == "motor" && $3 == n {print $4, $5, $6}')
    tpdo2s=${1:-0} torque=${2:-0} faults=${3:-0}
    if [ "$gap" = none ] || awk -v g="$gap" -v d="$deadline" 'BEGIN{exit !(g > d + 1)}'; then
      expect_stop=1
      [ "$code" = 0x8250 ] || { why="${why}node $node: RPDO1 gap ${gap} ms past the $deadline ms deadline, first EMCY $code, expected 0x8250; "; continue; }
      awk -v a="$at" -v d="$deadline" -v s="$VCAN_SLACK_MS" 'BEGIN{exit !(a >= d && a <= d + s)}' ||
        why="${why}node $node: EMCY 0x8250 $at ms after its last RPDO1, expected within [$deadline, $deadline + $VCAN_SLACK_MS] ms; "
      [ "$tpdo2s" -gt 0 ] && [ "$torque" -eq 0 ] || why="${why}node $node: torque actual after the EMCY: largest $torque over $tpdo2s TPDO2s, expected 0; "
      [ "$faults" -gt 0 ] || why="${why}node $node: statusword never showed the fault bit after the EMCY; "
      detail="${detail}node $node: RPDO1 gap ${gap} ms, EMCY 0x8250 after $at ms, torque actual 0; "
    elif awk -v g="$gap" -v d="$deadline" 'BEGIN{exit !(g < d)}'; then
      [ "$code" = none ] || why="${why}node $node: RPDO1 gap $gap ms within the $deadline ms deadline, yet EMCY $code; "
      detail="${detail}node $node: RPDO1 gap $gap ms, no EMCY; "
    else
      detail="${detail}node $node: RPDO1 gap $gap ms (at the deadline: either way), EMCY $code; "
      [ "$code" = 0x8250 ] && expect_stop=1
    fi
  done
  if [ "$expect_stop" -eq 1 ]; then
    grep -q "fault: RPDO timeout, EMCY 0x8250" "$dir/sim.log" || why="${why}the emulator did not log an RPDO timeout; "
    case $cause in *0x8250*) ;; *) why="${why}stop_cause '$cause', expected a safe stop naming EMCY 0x8250; " ;; esac
    [ "$rc" -eq 1 ] || why="${why}teleopd exit status $rc, expected 1 (a safe stop, not left); "
  else
    [ "$cause" = shutdown ] || why="${why}stop_cause '$cause', expected 'shutdown' (the stall was within the deadline); "
    [ "$rc" -eq 0 ] || why="${why}teleopd exit status $rc, expected 0; "
  fi
  # The plant's truth (plant_passivity, common.sh), within the books' noise bound from the RPDO1
  # torques (check-stall.awk).
  bound=$(echo "$out" | awk '$2 == "books_bound_J" {print $3}')
  plant_passivity "$dir" "${bound:-0}"
  why="$why$PASSIVITY_WHY"
  detail="${detail}plant: $PASSIVITY_DETAIL; "
  sync_gap=$(echo "$out" | awk '$2 == "sync_gap" {print $3}')
  if [ -z "$why" ]; then
    [ "${VCAN_VERBOSE:-}" = 1 ] && show_run "$dir"
    result "$name" PASS "SIGSTOP ${stall_ms} ms, SYNC gap ${sync_gap:-?} ms, deadline $deadline ms; ${detail}$( [ "$expect_stop" -eq 1 ] && echo "safe stop, " || echo "clean stop, ")tank min $tank_min J"
  else
    show_run "$dir"
    result "$name" FAIL "${why%; }"
  fi
}

stall stall-long 100
stall stall-short $((deadline / 3))

# stall-own: a stall made inside teleopd must not pass as the host's.
own_stall() {
  name=stall-own stall_ms=$((2 * deadline))
  dir=$(scenario_dir "$name")
  export TELEOPD_TEST_STALL="$stall_ms@1"
  start_run $cfg "$dir" $((VCAN_DURATION + 2))
  unset TELEOPD_TEST_STALL
  if ! wait_operation "$dir" 1 2; then
    end_run "$dir"; show_run "$dir"
    result "$name" FAIL "never reached operation (no RPDO1 with controlword 0x0F from both drives)"
    return
  fi
  wait_daemon $((VCAN_DURATION + 90))
  end_run "$dir"
  why=""
  # The hook's stall line: the hook names its cycle as it fires (a loaded host has stalls of its
  # own, longer ones too).
  hook_cycle=$(sed -n 's/.*TELEOPD_TEST_STALL: the cycle stalls now (its stall line: cycle \([0-9]*\)).*/\1/p' "$dir/teleopd.log" | head -n1)
  line=""
  [ -n "$hook_cycle" ] && line=$(grep -m1 "stall at cycle $hook_cycle:" "$dir/teleopd.log")
  ms=$(echo "$line" | sed -n 's/.*stall at cycle [0-9]*: \([0-9.]*\) ms.*/\1/p')
  case $line in
    *", teleopd's:"*) awk -v m="${ms:-0}" -v s="$stall_ms" 'BEGIN{exit !(m >= s)}' ||
                        why="${why}the stall logged is ${ms:-?} ms, shorter than the $stall_ms ms made; " ;;
    "") if [ -z "$hook_cycle" ]; then why="${why}the hook never fired (teleopd not running 1 s into operation); "
        else why="${why}teleopd logged no stall at cycle $hook_cycle, the hook's; "; fi ;;
    *) why="${why}teleopd gave its own stall to the host: ${line#*stall at cycle }; " ;;
  esac
  grep -q 'TELEOPD_TEST_STALL (a test hook)' "$dir/teleopd.log" || why="${why}the test hook was not armed; "
  cause=$(json_get "$dir/summary.json" stop_cause 2>/dev/null)
  case $cause in *0x8250*|*0xFF01*) ;; *) why="${why}stop_cause '$cause', expected the drives' monitor (0x8250 or 0xFF01); " ;; esac
  retries_before=$(cat "$VCAN_WORK/retries" 2>/dev/null || echo 0)
  if host_stalled "$dir/teleopd.log" "$deadline"; then
    echo "$retries_before" >"$VCAN_WORK/retries"  # not a real retry: undo the count
    why="${why}host_stalled excused teleopd's own stall: $HOST_STALL; "
  fi
  if [ -z "$why" ]; then
    [ "${VCAN_VERBOSE:-}" = 1 ] && show_run "$dir"
    result "$name" PASS "a ${stall_ms} ms stall made in the cycle: logged as ${line#*stall at cycle }; the drives stopped it ($cause); not excused: $HOST_STALL"
  else
    show_run "$dir"
    result "$name" FAIL "${why%; }"
  fi
}
own_stall
