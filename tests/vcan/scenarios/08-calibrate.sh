#!/bin/sh
# VCAN-RESULTS: calibrate-quick   (declared: run-all fails a name without a result line)
# Scenario 8 (issue 11): `teleopd calibrate --quick` against teleop-vcan-sim over vcan, through the
# same buses, start-up, safety and real-time cycle as a run.
#   calibrate-quick  the slave axis of configs/one-bus.yaml (0.1 N Coulomb, 2 N·s/m, sigma 0.5 mm):
#                    exit status 0, DIR/calibration.yaml and .json written, no estimate of the fit
#                    more than 4 standard errors above the emulator's values, the written Coulomb and
#                    viscous values at or below the estimates and not far below the truth. A run
#                    teleopd refused as too disturbed (overruns) is run once more, and said so.
. "$(dirname "$0")/common.sh"
need_teleop calibrate-quick || exit 0

dir=$(scenario_dir calibrate-quick)
# A calibration needs none of §V's gains: it runs at the highest rate whose period holds what the
# tier's probe measured (rate_for, timing.sh), down to 100 Hz (at 50 Hz the calibration's velocity
# loop overshoots its max_velocity: seen on a PC). Without a probe, the tier's rate.
cal_rate=$VCAN_RATE_HZ cal_why="the tier's rate"
if [ -n "${VCAN_PROBE_L99:-}" ]; then
  # shellcheck disable=SC2086
  cal_rate=$(rate_for "$VCAN_PROBE_L99" "$VCAN_PROBE_C99" "$VCAN_RATE_HEADROOM" $VCAN_CALIBRATE_RATES)
  cal_why="the highest of $VCAN_CALIBRATE_RATES Hz whose period holds $VCAN_RATE_HEADROOM x (wake-up p99 $VCAN_PROBE_L99 + compute p99 $VCAN_PROBE_C99 us)"
  [ -n "$cal_rate" ] || { cal_rate=${VCAN_CALIBRATE_RATES##* }; cal_why="none of $VCAN_CALIBRATE_RATES Hz holds the probe's figures: the floor"; }
fi
echo "calibrating at $cal_rate Hz: $cal_why"
timing_for_rate "$cal_rate"
render_configs "$dir/configs"
make_config "$dir/configs/one-bus.yaml" "$dir/teleopd.yaml" "CANDUMP=$dir/teleopd-can.log"
# The drives' monitors and teleopd's limits outlast the VM's stalls (a 98 ms one stopped this
# scenario in CI through the 50 ms RPDO deadline): a calibration, unlike teleoperation, pays
# nothing for a long deadline (no tank reserve), and its subject is the fit. Scenario 6 tests
# the deadline, scenario 2 the heartbeats.
sed -i -e "s/interface: vcan0/interface: $IFACE0/" \
  -e "s/^\(  drive_deadline_ms:\) [0-9]*/\1 250/" -e "s/^\(  sync_timeout_ms:\) [0-9]*/\1 600/" \
  -e "s/^\(  max_missed_cycles:\) [0-9]*/\1 250/" -e "s/^\(  drive_heartbeat_timeout_ms:\) [0-9]*/\1 1000/" \
  -e "s/^\(  drive_consumer_timeout_ms:\) [0-9]*/\1 1000/" "$dir/teleopd.yaml"
for kv in "drive_deadline_ms: 250" "sync_timeout_ms: 600" "max_missed_cycles: 250" "drive_heartbeat_timeout_ms: 1000" \
          "drive_consumer_timeout_ms: 1000"; do  # a key that moved fails here, not as a short monitor
  grep -q "^  $kv\( \|$\)" "$dir/teleopd.yaml" || { result calibrate-quick FAIL "the config has no '$kv' after the edit"; exit 0; }
done
cat >>"$dir/teleopd.yaml" <<'YAML'

calibration:
  travel: [-0.15, 0.15]    # clear of the wall at -0.2
  # Headroom above the fastest segment: under TCG a quarter of the samples can be held or late,
  # and the wake-ups jitter by milliseconds: the filtered velocity overshoots more than on a PC.
  velocities: [0.01, 0.03, 0.08, 0.2]
  max_velocity: 0.8
  max_torque: 3.0
  stiffness: 50            # the velocity loop's PD (required with a real bus: vcan is one)
  damping: 5
YAML
calibrate_run() {
  rm -rf "$dir/out"
  start_candump "$dir/capture.log" "$IFACE0"
  "$SIM" --config "$dir/teleopd.yaml" --interface "$IFACE0" >"$dir/sim.log" 2>&1 &
  SIM_PID=$!
  wait_for_line "$dir/sim.log" 'emulating' 20 || echo "teleop-vcan-sim did not say 'emulating' within 20 s"
  "$TELEOPD" calibrate --config "$dir/teleopd.yaml" --out "$dir/out" --axes slave --quick >"$dir/teleopd.log" 2>&1 &
  DAEMON_PID=$!
  wait_daemon 150
  end_run "$dir"
}
calibrate_run
# teleopd refuses to fit a record whose cycle overran too often (README "Calibrate on an unloaded
# machine"): right for the product, but the fit was not tested. Once more, and the result says so.
retried=""
refusal=$(grep -o 'the cycle was too disturbed for a fit: [^;]*' "$dir/teleopd.log" | head -n 1)
if [ -n "$refusal" ]; then
  retried="; run again once: $refusal"
  echo "VCAN-RETRY calibrate-quick: $refusal"
  cp "$dir/teleopd.log" "$dir/teleopd.refused.log"
  calibrate_run
fi

why=""
[ "$DAEMON_RC" -eq 0 ] || why="teleopd calibrate exit status $DAEMON_RC; "
yaml="$dir/out/calibration.yaml"
[ -s "$yaml" ] || why="${why}no calibration.yaml; "
[ -s "$dir/out/calibration.json" ] || why="${why}no calibration.json; "
# The fit's estimates with their standard errors, from the fragment's comments:
#   "# fit I+ A +- a (lower bound ..), I- B +- b (lower bound ..)" and "viscous: W   # fit V +- v, ..."
fit=$(awk '
  $1 == "coulomb:" && c == "" {c = $2}
  $1 == "#" && $2 == "fit" && $3 == "I+" {ip = $4; sp = $6; gsub(/[(),]/, "", sp); im = $11; sm = $13}
  $1 == "viscous:" && v == "" {v = $2; vf = $5; vs = $7; gsub(/,/, "", vs)}
  END {print c, v, ip, sp, im, sm, vf, vs}' "$yaml" 2>/dev/null)
set -- $fit
if [ $# -eq 8 ]; then
  coulomb=$1 viscous=$2
  # A 95 % one-sided bound lies above the truth in 5 % of honest calibrations, so the check is not
  # "bound <= truth" (that fails one run in ten, by design) but what makes the bound right: no
  # estimate more than 4 of its standard errors above the emulator's value (the side that would
  # credit energy never dissipated; 1 in 3·10^4 for honest errors), each written value at or
  # below its estimate, and not far below the truth. Below the truth is the safe side, and under
  # TCG the Coulomb estimates lean there (z -1.7 to -2.6: steps that span an overrun are
  # recorded once), so it is bounded by "not far below", not by z.
  verdict=$(awk -v c="$1" -v v="$2" -v ip="$3" -v sp="$4" -v im="$5" -v sm="$6" -v vf="$7" -v vs="$8" 'BEGIN {
    zp = (ip - 0.1) / sp; zm = (im - 0.1) / sm; zv = (vf - 2.0) / vs
    ok = zp <= 4 && zm <= 4 && zv <= 4 && c <= ip && c <= im && v <= vf && c >= 0.05 && v >= 1.0
    printf "%s z(I+) %+.2f z(I-) %+.2f z(b_v) %+.2f\n", ok ? "ok" : "bad", zp, zm, zv }')
  zs=${verdict#* }
  case $verdict in ok*) ;; *)
    why="${why}written coulomb $coulomb viscous $viscous, fit I+ $3 +- $4, I- $5 +- $6, b_v $7 +- $8 ($zs): expected no estimate more than 4 standard errors above the emulator's 0.1 N and 2 N·s/m, the written values at or below the estimates and not far below the truth; " ;;
  esac
else
  why="${why}no coulomb/viscous and fit comments in calibration.yaml; "
fi
# How well the cycle held its period (a disturbed one biases the fit: README "Calibrate on an
# unloaded machine"): teleopd's own count.
held=$(sed -n 's/^teleopd: .* \([0-9]*\) cycles;.* overruns \([0-9]*\); missed feedback \([0-9]*\);.*/\1 cycles, \2 periods overrun, \3 samples held/p' "$dir/teleopd.log")
if [ -z "$why" ]; then
  result calibrate-quick PASS "at $cal_rate Hz: written coulomb $coulomb N, viscous $viscous N·s/m (emulator: 0.1, 2.0; $zs); $(grep -c . "$yaml") lines of fragment; ${held:-no summary line}$retried"
else
  show "$dir/teleopd.log" "teleopd calibrate"
  [ -s "$yaml" ] && show "$yaml" "calibration.yaml"
  result calibrate-quick FAIL "at $cal_rate Hz: ${why%; }; ${held:-no summary line}$retried"
fi
