#!/bin/sh
# VCAN-RESULTS: station-deadman   (declared: run-all fails a name without a result line)
# Scenario 11 (issue 23): the operator's station over vcan. configs/one-bus.yaml edited by
# configs/station.awk: the slave starts 0.15 m from the master (reference.mode absolute), and a
# dead-man input (bit 16 of the master drive's 0x60FD, in its TPDO3) is pressed at 3 s, released
# at 10 s and pressed again at 12 s by teleop-vcan-sim (sim.inputs, plant time). Checked:
#   - teleopd's journal lines, in order: disengaged -> aligning (dead-man input pressed),
#     aligning -> engaged (aligned), engaged -> disengaged (dead-man input released), and again
#     disengaged -> aligning or engaged (dead-man input pressed); the summary: a clean stop, one
#     release;
#   - the plant's truth (teleop-vcan-sim's last lines): the slave's top speed in operation within
#     2.5 times station.align.max_velocity (0.05 m/s; the master itself moves at most 0.02 m/s),
#     and no energy created (plant_passivity, common.sh). Why 2.5: the slave's PD overshoots the
#     reference's speed by what the period and the velocity filter's lag allow: 1.2 times at
#     1 kHz (test_station.cpp, Deadman.*), 1.6 times at the VM's 125 Hz in virtual time
#     (0.0803 m/s) and over vcan on an idle host (0.0799), 1.84 times in a CI run whose cycles held
#     more of their feedback (0.0920, 2026-12-24); the control below jumps at 4 times;
#   - the same config in virtual time (teleopd --virtual-time) keeps the bound too, and with the
#     align bound lifted to 100 m/s it does not (the positive control: the check can fail).
# A run stopped by a stall of the VM past the drives' deadline (host_stalled) is run again once.
. "$(dirname "$0")/common.sh"
need_teleop station-deadman || exit 0

name=station-deadman
duration=16
awk -f "$VCAN_CONFIG_TEMPLATES/station.awk" "$VCAN_CONFIGS/one-bus.yaml" >"$VCAN_CONFIGS/station.yaml" ||
  { result "$name" FAIL "configs/station.awk did not apply to one-bus.yaml"; exit 0; }
align_v=$(sed -n 's/^  align: {max_velocity: \([0-9.]*\),.*/\1/p' "$VCAN_CONFIGS/station.yaml")
speed_bound=$(awk -v v="$align_v" 'BEGIN { printf "%.4f", 2.5 * v }')

retried=""
for attempt in 1 2; do
  dir=$(scenario_dir "$name")
  start_run station "$dir" "$duration"
  wait_daemon $((duration + 90))
  end_run "$dir"
  [ "$attempt" -eq 1 ] && host_stalled "$dir/teleopd.log" "$(expect_value one-bus drive_deadline_ms)" || break
  retried="; run again once: $HOST_STALL"
  set_aside_stalled "$name" "$dir"
done

why=""
if [ "$DAEMON_RC" -eq 124 ]; then why="teleopd still running 90 s after --duration $duration; "
elif [ "$DAEMON_RC" -ne 0 ]; then why="teleopd exit status $DAEMON_RC; "; fi
if [ -f "$dir/summary.json" ]; then
  state=$(json_get "$dir/summary.json" state) cause=$(json_get "$dir/summary.json" stop_cause)
  releases=$(json_get "$dir/summary.json" deadman_releases) tank_min=$(json_get "$dir/summary.json" tank_min_J)
  [ "$state" = stopped ] && [ "$cause" = shutdown ] || why="${why}summary state '$state', stop_cause '$cause' (expected stopped, shutdown); "
  [ "$releases" = 1 ] || why="${why}summary deadman_releases '$releases', expected 1; "
else
  why="${why}no summary written; "
fi
# The station's changes, in order, as teleopd logged them.
changes=$(sed -n 's/.*teleopd: station \(.*\) at cycle [0-9]*$/\1/p' "$dir/teleopd.log")
# The second press finds the slave held within the tolerance of a master that hardly moved (0.02 m
# amplitude): it may align in its first cycle, and a telemetry sample then shows no aligning.
order=$(echo "$changes" | awk '
  BEGIN { n = split("disengaged -> aligning (dead-man input pressed)|aligning -> engaged (aligned)|engaged -> disengaged (dead-man input released)|disengaged -> ", want, "|"); k = 1 }
  k < n && $0 == want[k] { k++; next }
  k == n && ($0 == want[k] "aligning (dead-man input pressed)" || $0 == want[k] "engaged (dead-man input pressed)") { k++ }
  END { if (k <= n) print "missing, in order: " want[k] (k == n ? "aligning or engaged (dead-man input pressed)" : "") }')
# A run whose cycles held their feedback in more than VCAN_MOTION_MAX_HELD of them (common.sh,
# plant_checks: a loaded VM) books each held period at its worst case, and its slave is slowed by
# design: it may not finish aligning. Then the press and the release are checked, not the align,
# and the result says so.
held=$(json_get "$dir/summary.json" missed_feedback) running=$(json_get "$dir/summary.json" running_cycles)
if awk -v h="${held:-0}" -v r="${running:-0}" -v m="$VCAN_MOTION_MAX_HELD" 'BEGIN { exit !(r > 0 && h / r > m) }'; then
  motion="; align NOT required: ${held} of ${running} running cycles held their feedback (more than $VCAN_MOTION_MAX_HELD)"
  order=$(echo "$changes" | awk '
    BEGIN { n = split("disengaged -> aligning (dead-man input pressed)|-> disengaged (dead-man input released)", want, "|"); k = 1 }
    k <= n && index($0, want[k]) > 0 { k++ }
    END { if (k <= n) print "missing, in order: " want[k] }')
else
  motion="; ${held:-?} of ${running:-?} running cycles held their feedback"
fi
[ -z "$order" ] || why="${why}station changes $order (logged: $(echo "$changes" | tr '\n' ';')); "
# The plant's truth: the slave's top speed in operation, and passivity.
speed=$(sed -n 's/^teleop-vcan-sim: in operation.*slave speed max \([0-9.e+-]*\) m\/s.*/\1/p' "$dir/sim.log" | tail -n1)
[ -n "$speed" ] || why="${why}teleop-vcan-sim reported no slave speed; "
awk -v s="${speed:-1e9}" -v b="$speed_bound" 'BEGIN { exit !(s <= b) }' ||
  why="${why}the slave's top speed ${speed:-?} m/s beyond 2.5 x the align bound ($speed_bound m/s); "
plant_passivity "$dir" "$VCAN_CREATED_BOUND_J"
why="$why$PASSIVITY_WHY"
# With the align not required (above), a slave that hardly moved is what was allowed: the energy
# check stands, the friction it guards against does not.
case $motion in
  *"NOT required"*) why=$(echo "$why" | sed 's/friction dissipated [^;]*(the slave hardly moved); //') ;;
esac
# Virtual time: the same config keeps the bound; with the bound lifted, the slave jumps.
twin_speed() {
  "$TELEOPD" --virtual-time --config "$1" --duration "$duration" >"$2" 2>&1
  sed -n 's/.*slave speed max \([0-9.e+-]*\) m\/s.*/\1/p' "$2" | tail -n1
}
twin=$(twin_speed "$dir/teleopd.yaml" "$dir/virtual-time.log")
sed 's/^  align: {max_velocity: [0-9.]*, max_acceleration: [0-9.]*,/  align: {max_velocity: 100, max_acceleration: 10000,/' \
  "$dir/teleopd.yaml" >"$dir/unbounded.yaml"
control=$(twin_speed "$dir/unbounded.yaml" "$dir/virtual-time-unbounded.log")
awk -v s="${twin:-1e9}" -v b="$speed_bound" 'BEGIN { exit !(s <= b) }' ||
  why="${why}in virtual time the slave's top speed ${twin:-?} m/s beyond $speed_bound m/s; "
awk -v s="${control:-0}" -v b="$speed_bound" 'BEGIN { exit !(s > b) }' ||
  why="${why}the positive control (align bound lifted) kept ${control:-?} m/s <= $speed_bound m/s: the check shows nothing; "
detail="${motion#; }; slave speed max ${speed:-?} m/s (virtual time ${twin:-?}, bound $speed_bound; align bound lifted: ${control:-?}), tank min ${tank_min:-?} J, $PASSIVITY_DETAIL; station: $(echo "$changes" | tr '\n' ';')"
if [ -z "$why" ]; then
  result "$name" PASS "$detail$retried"
else
  show_run "$dir"
  result "$name" FAIL "${why%; }; $detail$retried"
fi
