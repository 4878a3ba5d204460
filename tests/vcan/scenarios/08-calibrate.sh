#!/bin/sh
# Scenario 8 (issue 11): `teleopd calibrate --quick` against teleop-vcan-sim over vcan, through the
# same buses, start-up, safety and real-time cycle as a run.
#   calibrate-quick  the slave axis of configs/one-bus.yaml (0.1 N Coulomb, 2 N·s/m, sigma 0.5 mm):
#                    exit status 0, DIR/calibration.yaml and .json written, the written Coulomb and
#                    viscous values at most the emulator's (a lower bound) and not far below it
. "$(dirname "$0")/common.sh"
need_teleop calibrate-quick || exit 0

dir=$(scenario_dir calibrate-quick)
make_config "$VCAN_CONFIGS/one-bus.yaml" "$dir/teleopd.yaml" "CANDUMP=$dir/teleopd-can.log"
sed -i "s/interface: vcan0/interface: $IFACE0/" "$dir/teleopd.yaml"
cat >>"$dir/teleopd.yaml" <<'YAML'

calibration:
  travel: [-0.15, 0.15]    # clear of the wall at -0.2
  # Headroom above the fastest segment: under TCG a quarter of the samples can be held or late,
  # and the wake-ups jitter by milliseconds: the filtered velocity overshoots more than on a PC.
  velocities: [0.01, 0.03, 0.08, 0.2]
  max_velocity: 0.8
  max_torque: 3.0
YAML
start_candump "$dir/capture.log" "$IFACE0"
"$SIM" --config "$dir/teleopd.yaml" --interface "$IFACE0" >"$dir/sim.log" 2>&1 &
SIM_PID=$!
wait_for_line "$dir/sim.log" 'emulating' 20 || echo "teleop-vcan-sim did not say 'emulating' within 20 s"
"$TELEOPD" calibrate --config "$dir/teleopd.yaml" --out "$dir/out" --axes slave --quick >"$dir/teleopd.log" 2>&1 &
DAEMON_PID=$!
wait_daemon 150
end_run "$dir"

why=""
[ "$DAEMON_RC" -eq 0 ] || why="teleopd calibrate exit status $DAEMON_RC; "
yaml="$dir/out/calibration.yaml"
[ -s "$yaml" ] || why="${why}no calibration.yaml; "
[ -s "$dir/out/calibration.json" ] || why="${why}no calibration.json; "
coulomb=$(awk '$1 == "coulomb:" {print $2; exit}' "$yaml" 2>/dev/null)
viscous=$(awk '$1 == "viscous:" {print $2; exit}' "$yaml" 2>/dev/null)
if [ -n "$coulomb" ] && [ -n "$viscous" ]; then
  awk -v c="$coulomb" -v v="$viscous" 'BEGIN{exit !(c <= 0.1 && c >= 0.05 && v <= 2.0 && v >= 1.0)}' ||
    why="${why}written coulomb $coulomb viscous $viscous: expected at most the emulator's 0.1 N and 2 N·s/m, and not far below; "
else
  why="${why}no coulomb/viscous in calibration.yaml; "
fi
if [ -z "$why" ]; then
  result calibrate-quick PASS "written coulomb $coulomb N, viscous $viscous N·s/m (emulator: 0.1, 2.0); $(grep -c . "$yaml") lines of fragment"
else
  show "$dir/teleopd.log" "teleopd calibrate"
  [ -s "$yaml" ] && show "$yaml" "calibration.yaml"
  result calibrate-quick FAIL "${why%; }"
fi
