# The vcan tier's timing, chosen once per run (sourced by common.sh; POSIX sh, busybox in the VM).
#
# The tier tests protocol, sequencing and faults between processes, not latency. Under QEMU/TCG
# the cycle rate a VM sustains differs between machines of the same kind (on some, 1 kHz reaches
# only ~500 Hz with 20 ms gaps), so in a VM the rate comes from a measurement: a short probe run
# of the real cycle (teleopd and teleop-vcan-sim on vcan0, the one-bus config) at the lowest rate
# of VCAN_RATES, whose summary gives the wake-up latency L and the compute time C (wake-up to
# torques sent, the wait for feedback included) of every cycle. A cycle needs L + C of its
# period; the tier takes the highest rate whose period holds the 99th percentiles twice over:
#     period >= VCAN_RATE_HEADROOM x (L99 + C99)             (headroom 2 by default)
# and the lowest rate when none does (it says so). The probe runs at the lowest rate because a
# probe at 1 kHz overloads a slow VM and measures its own overload. The lowest rate is 125 Hz:
# under TCG the emulator's TPDOs often come after half a period, and a held sample is booked at
# its worst case, which drains the tank and stills the slave (at 250 Hz in a loaded VM more
# samples were held than not, and the slave dissipated 0.02 J where virtual time says 0.17 J; at
# 125 Hz a quarter were held). The §V gains still track at 125 Hz (in virtual time, 6 s: 56 mm
# RMS and 0.29 J, against 35 mm and 0.36 J at 250 Hz); at 100 Hz k_ds T / m = 1 for the slave
# and the tank runs out within a second, on any machine.
# On a host whose kernel has vcan nothing is measured: 1 kHz, as configured for a lab.
# The probe also gives the cycle's own CPU time per period: its median above VCAN_CPU_BUDGET_US
# fails the tier (run-all), so that a slower cycle is a failure, not a lower rate.
# VCAN_RATE_HZ=N (--env) skips the probe.
#
# Everything that scales with the period is derived here, in one place, and filled into the
# configs and their .expect files (render_configs: @RATE_HZ@, ...):
#   FEEDBACK_DEADLINE_US  half the period (the TPDOs' wait; the rest is for compute and send)
#   MAX_MISSED_CYCLES     about 100 ms of held feedback, at least 10 periods (the force sensor's
#                         TPDOs, sent last by the emulator, come late in bursts under TCG)
#   DRIVE_DEADLINE_MS     the drives' RPDO deadline (safety.drive_deadline_ms, 0x1400:05): 3
#                         periods, at least VCAN_DEADLINE_FLOOR_MS (10 ms on a host; 50 ms in the
#                         VM, whose cycle has gaps of up to ~30 ms under TCG: a deadline below the
#                         gaps would stop every operation scenario). Below 100 ms: scenario 6
#                         stalls teleopd for 100 ms and expects the deadline to stop the drives.
#   SYNC_TIMEOUT_MS       the drives' SYNC monitor: 50 ms, at least 10 periods and twice the RPDO
#                         deadline (after a stall the deadline must act first: EMCY 0x8250)
#   MAX_ACCELERATION      safety.max_acceleration, m/s^2: the limiter's stall reserve grows with
#                         a_max h^2 (h = period + RPDO deadline), and with the VM's 50 ms deadline
#                         a_max = 50 leaves the slave still (0.04 J of friction in 20 s, where the
#                         plant dissipates 1.5 J at 1 kHz). a_max = 0.75 m/s / h: 14 m/s^2 at
#                         250 Hz and 50 ms, 68 at 1 kHz and 10 ms. It is a claim about the plant
#                         that a run must keep: the operation scenarios fail when the emulator's
#                         slave accelerated beyond it (plant_checks, common.sh). In virtual time
#                         (teleopd --virtual-time) it held: max 11.3 and 27.4 m/s^2.
# choose_timing sets and exports VCAN_RATE_HZ, the variables above, VCAN_TIMING (one line: the
# choice and why) and VCAN_CONFIGS (the rendered configs, $VCAN_WORK/configs).
: "${VCAN_RATES:=1000 500 250 125}"
: "${VCAN_RATE_HEADROOM:=2}"
: "${VCAN_PROBE_S:=2}"
# The cycle's CPU time per period (its median in the probe) above which the tier fails. Under TCG
# the median was 1147 us at 250 Hz with the host's 2 cores loaded 3.5 times over (on a PC: ~25 us
# on sim buses); a cycle 5 times slower fails.
: "${VCAN_CPU_BUDGET_US:=5000}"
# Scenarios that need no particular rate (a calibration: no §V gains) take the rate their cycle
# holds (rate_for), down to this floor.
: "${VCAN_CALIBRATE_RATES:=250 200 125 100}"

# timing_for_rate HZ: the period-scaled values for that rate.
timing_for_rate() {
  VCAN_RATE_HZ=$1
  _period_us=$((1000000 / VCAN_RATE_HZ))
  VCAN_FEEDBACK_DEADLINE_US=$((_period_us / 2))
  VCAN_MAX_MISSED_CYCLES=$(( (100000 + _period_us - 1) / _period_us ))
  [ "$VCAN_MAX_MISSED_CYCLES" -ge 10 ] || VCAN_MAX_MISSED_CYCLES=10
  if [ -n "${VCAN_IN_VM:-}" ]; then _floor=${VCAN_DEADLINE_FLOOR_MS:-50}; else _floor=${VCAN_DEADLINE_FLOOR_MS:-10}; fi
  VCAN_DRIVE_DEADLINE_MS=$(( (3 * _period_us + 999) / 1000 ))
  [ "$VCAN_DRIVE_DEADLINE_MS" -ge "$_floor" ] || VCAN_DRIVE_DEADLINE_MS=$_floor
  VCAN_SYNC_TIMEOUT_MS=$(( 10 * _period_us / 1000 ))
  [ "$VCAN_SYNC_TIMEOUT_MS" -ge 50 ] || VCAN_SYNC_TIMEOUT_MS=50
  [ "$VCAN_SYNC_TIMEOUT_MS" -ge $((2 * VCAN_DRIVE_DEADLINE_MS)) ] || VCAN_SYNC_TIMEOUT_MS=$((2 * VCAN_DRIVE_DEADLINE_MS))
  VCAN_MAX_ACCELERATION=$(awk -v t="$_period_us" -v d="$VCAN_DRIVE_DEADLINE_MS" 'BEGIN{printf "%.0f", 0.75 / (t * 1e-6 + d * 1e-3)}')
  export VCAN_RATE_HZ VCAN_FEEDBACK_DEADLINE_US VCAN_MAX_MISSED_CYCLES VCAN_SYNC_TIMEOUT_MS VCAN_DRIVE_DEADLINE_MS \
    VCAN_MAX_ACCELERATION
}

# render_configs DIR: the config templates with the current timing, into DIR.
render_configs() {
  mkdir -p "$1"
  for _t in "$VCAN_CONFIG_TEMPLATES"/*.yaml "$VCAN_CONFIG_TEMPLATES"/*.expect; do
    _out="$1/$(basename "$_t")"
    cp "$_t" "$_out"
    sed -i -e "s|@RATE_HZ@|$VCAN_RATE_HZ|g" -e "s|@FEEDBACK_DEADLINE_US@|$VCAN_FEEDBACK_DEADLINE_US|g" \
      -e "s|@MAX_MISSED_CYCLES@|$VCAN_MAX_MISSED_CYCLES|g" -e "s|@SYNC_TIMEOUT_MS@|$VCAN_SYNC_TIMEOUT_MS|g" \
      -e "s|@DRIVE_DEADLINE_MS@|$VCAN_DRIVE_DEADLINE_MS|g" -e "s|@MAX_ACCELERATION@|$VCAN_MAX_ACCELERATION|g" "$_out"
  done
}

# probe_cycle HZ: runs the real cycle at HZ for VCAN_PROBE_S s; sets PROBE_L99 PROBE_C99 (us),
# PROBE_OVERRUNS, PROBE_CYCLES, PROBE_MISSED, or returns 1 (no summary).
probe_cycle() {
  timing_for_rate "$1"
  VCAN_CONFIGS=$VCAN_WORK/probe-configs
  render_configs "$VCAN_CONFIGS"
  _dir=$(scenario_dir timing-probe)
  start_run one-bus "$_dir" "$VCAN_PROBE_S"
  wait_daemon $((VCAN_PROBE_S + 60))
  end_run "$_dir"
  [ -f "$_dir/summary.json" ] || { show_run "$_dir"; return 1; }
  # The summary's objects are one line each: {"p50_us": .., "p99_us": .., ...}.
  PROBE_L99=$(grep '"wakeup_latency"' "$_dir/summary.json" | sed 's/.*"p99_us": *\([0-9.e+]*\).*/\1/')
  PROBE_C99=$(grep '"compute_time"' "$_dir/summary.json" | sed 's/.*"p99_us": *\([0-9.e+]*\).*/\1/')
  PROBE_OVERRUNS=$(json_get "$_dir/summary.json" overruns)
  PROBE_CYCLES=$(json_get "$_dir/summary.json" cycles)
  PROBE_MISSED=$(json_get "$_dir/summary.json" missed_feedback)
  PROBE_CPU50=$(grep '"cycle_cpu_time"' "$_dir/summary.json" | sed 's/.*"p50_us": *\([0-9.e+]*\).*/\1/')
  PROBE_CPU99=$(grep '"cycle_cpu_time"' "$_dir/summary.json" | sed 's/.*"p99_us": *\([0-9.e+]*\).*/\1/')
  [ -n "$PROBE_L99" ] && [ -n "$PROBE_C99" ] && [ -n "$PROBE_CPU50" ]
}

# rate_for L99 C99 HEADROOM RATES...: the highest of RATES whose period holds HEADROOM x (the
# probe's wake-up p99 L99 + compute p99 C99, us), or nothing.
rate_for() {
  _need=$(awk -v l="$1" -v c="$2" -v h="$3" 'BEGIN{printf "%.0f", h * (l + c)}')
  shift 3
  for _r in "$@"; do
    if [ $((1000000 / _r)) -ge "$_need" ]; then echo "$_r"; return 0; fi
  done
}

choose_timing() {
  _slowest=$(echo "$VCAN_RATES" | awk '{print $NF}')
  if [ -n "${VCAN_RATE_HZ:-}" ]; then
    timing_for_rate "$VCAN_RATE_HZ"
    VCAN_TIMING="rate $VCAN_RATE_HZ Hz (given)"
  elif [ -z "${VCAN_IN_VM:-}" ]; then
    timing_for_rate 1000
    VCAN_TIMING="rate 1000 Hz (a host kernel with vcan: as configured for a lab, not measured)"
  elif ! need_teleop timing-probe >/dev/null || ! probe_cycle "$_slowest"; then
    timing_for_rate "$_slowest"
    VCAN_TIMING="rate $_slowest Hz (the probe did not run; the slowest of $VCAN_RATES)"
  else
    _need=$(awk -v l="$PROBE_L99" -v c="$PROBE_C99" -v h="$VCAN_RATE_HEADROOM" 'BEGIN{printf "%.0f", h * (l + c)}')
    # shellcheck disable=SC2086
    _chosen=$(rate_for "$PROBE_L99" "$PROBE_C99" "$VCAN_RATE_HEADROOM" $VCAN_RATES)
    _why="probe at $_slowest Hz for $VCAN_PROBE_S s: wake-up p99 ${PROBE_L99} us, compute p99 ${PROBE_C99} us, cycle CPU time p50 ${PROBE_CPU50} us p99 ${PROBE_CPU99} us, overruns $PROBE_OVERRUNS and missed feedback $PROBE_MISSED in $PROBE_CYCLES cycles; needs a period >= $VCAN_RATE_HEADROOM x (wake-up p99 + compute p99) = $_need us"
    # What teleopd controls is its own CPU time: a slower cycle fails the tier, it does not just
    # lower the rate. The median, not the tail: a loaded host stretches the tail (TCG counts a
    # vCPU the host took away as the guest's CPU time), a slower cycle moves the median.
    if awk -v c="$PROBE_CPU50" -v b="$VCAN_CPU_BUDGET_US" 'BEGIN{exit !(c > b)}'; then
      VCAN_TIMING_FAILED="the cycle's CPU time p50 is ${PROBE_CPU50} us, over the tier's budget of $VCAN_CPU_BUDGET_US us (VCAN_CPU_BUDGET_US)"
    fi
    VCAN_PROBE_L99=$PROBE_L99 VCAN_PROBE_C99=$PROBE_C99
    export VCAN_PROBE_L99 VCAN_PROBE_C99
    if [ -z "$_chosen" ]; then
      _chosen=$_slowest
      _why="$_why: none of $VCAN_RATES Hz has it, taking the slowest (late feedback is held, and counted)"
    fi
    timing_for_rate "$_chosen"
    VCAN_TIMING="rate $VCAN_RATE_HZ Hz ($_why)"
  fi
  VCAN_TIMING="$VCAN_TIMING; feedback deadline $VCAN_FEEDBACK_DEADLINE_US us, feedback held at most $VCAN_MAX_MISSED_CYCLES cycles, drives' SYNC timeout $VCAN_SYNC_TIMEOUT_MS ms, drives' RPDO deadline $VCAN_DRIVE_DEADLINE_MS ms, max_acceleration $VCAN_MAX_ACCELERATION m/s^2"
  VCAN_CONFIGS=$VCAN_WORK/configs
  render_configs "$VCAN_CONFIGS"
  export VCAN_CONFIGS VCAN_TIMING
}
