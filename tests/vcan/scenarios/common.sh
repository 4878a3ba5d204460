# Helpers of the scenario scripts (POSIX sh: they run under busybox sh in the VM and under
# sh/bash on a host with vcan). Environment, set by run-all:
#   VCAN_BIN      directory holding teleopd, teleop-vcan-sim, test_drivers (missing ones: SKIP)
#   VCAN_WORK     scratch directory (logs, captures); each scenario uses $VCAN_WORK/<name>
#   VCAN_IFACES   the vcan interfaces for the buses, in config order ("vcan0 vcan1")
#   VCAN_REPLAY_IFACE  a vcan that nobody else uses (scenario 4)
#   VCAN_DURATION seconds of operation in the operation scenarios
#   VCAN_SLACK_MS allowance added to every configured timeout (TCG is not real time)
#   VCAN_VERBOSE  1: print every log, not only on failure
VCAN_SCENARIOS=$(cd "$(dirname "$0")" && pwd)
: "${VCAN_WORK:=/tmp/vcan}"
: "${VCAN_IFACES:=vcan0 vcan1}"
: "${VCAN_REPLAY_IFACE:=vcan2}"
: "${VCAN_DURATION:=3}"
if [ -n "${VCAN_IN_VM:-}" ]; then : "${VCAN_SLACK_MS:=500}"; else : "${VCAN_SLACK_MS:=100}"; fi
IFACE0=$(echo "$VCAN_IFACES" | awk '{print $1}')
IFACE1=$(echo "$VCAN_IFACES" | awk '{print $2}')

# The configs the scenarios use: configs/*.yaml|expect with the timing filled in (timing.sh).
# run-all chooses the timing once and exports VCAN_CONFIGS; a scenario run by hand gets 1 kHz.
VCAN_CONFIG_TEMPLATES=$(cd "$VCAN_SCENARIOS/../configs" && pwd)
. "$VCAN_SCENARIOS/timing.sh"
if [ -z "${VCAN_CONFIGS:-}" ] && [ -z "${VCAN_CHOOSE_TIMING:-}" ]; then
  timing_for_rate "${VCAN_RATE_HZ:-1000}"
  VCAN_CONFIGS=$VCAN_WORK/configs
  render_configs "$VCAN_CONFIGS"
fi

# result NAME PASS|FAIL|SKIP REASON...: the one line the runner parses.
result() {
  _name=$1 _status=$2
  shift 2
  echo "VCAN-RESULT $_name $_status $*"
}

# need_bin NAME: the path of a project binary, or nothing (the caller reports SKIP).
need_bin() {
  if [ -x "$VCAN_BIN/$1" ]; then echo "$VCAN_BIN/$1"; return 0; fi
  return 1
}
need_tool() { command -v "$1" >/dev/null 2>&1; }

# show FILE [TITLE]: a log, indented, for the console (the runner shows it on failure).
show() {
  [ -f "$1" ] || { echo "  (no $1)"; return 0; }
  echo "  ---- ${2:-$1} ($(wc -l <"$1") lines, last 60) ----"
  tail -n 60 "$1" | sed 's/^/  | /'
}

# json_get FILE KEY: the value of "KEY" in a flat JSON object (a string without its quotes, or
# a number/true/false/null as written). Nested objects: the first "KEY" anywhere.
json_get() {
  tr -d '\n' <"$1" | sed -n "s/.*\"$2\"[[:space:]]*:[[:space:]]*\(\"[^\"]*\"\|[^,}]*\).*/\1/p" |
    sed 's/^"//; s/"$//; s/[[:space:]]*$//' | head -n1
}

# alive PID: the process runs (a zombie, ended but not yet reaped, does not count).
alive() {
  _st=$(sed 's/.*) //' "/proc/$1/stat" 2>/dev/null | cut -d' ' -f1)
  [ -n "$_st" ] && [ "$_st" != Z ]
}

# wait_gone PID SECONDS: waits for a child to end; 0 when it did (not yet reaped: `wait PID`
# then gives its exit status), 1 when it still runs.
wait_gone() {
  _n=$(($2 * 10))
  while [ "$_n" -gt 0 ]; do
    alive "$1" || return 0
    sleep 0.1
    _n=$((_n - 1))
  done
  alive "$1" && return 1
  return 0
}

# stop_pid PID: SIGTERM, then SIGKILL after 5 s, and reaps it. Only ever our own children, by pid.
stop_pid() {
  [ -n "$1" ] || return 0
  kill -TERM "$1" 2>/dev/null || return 0
  wait_gone "$1" 5 || kill -KILL "$1" 2>/dev/null
  wait "$1" 2>/dev/null
  return 0
}

# wait_for_line FILE PATTERN SECONDS: until FILE has a line matching the extended regex.
wait_for_line() {
  _n=$(($3 * 10))
  while [ "$_n" -gt 0 ]; do
    grep -Eq "$2" "$1" 2>/dev/null && return 0
    sleep 0.1
    _n=$((_n - 1))
  done
  return 1
}

# start_candump FILE IFACE...: candump -L of all frames and error frames on the interfaces.
# Sets CANDUMP_PID.
start_candump() {
  _out=$1
  shift
  _args=""
  for _i in "$@"; do _args="$_args $_i,0:0,#FFFFFFFF"; done
  # shellcheck disable=SC2086
  # (-L with -e is refused: the error mask in the filter is enough, error frames are logged as
  # 200000xx#...)
  # -r: a 4 MiB receive buffer (root in the VM: beyond rmem_max), so that a loaded VM that does
  # not schedule candump for a while loses no frame; -d: what it lost anyway (DROPCOUNT lines,
  # check-candump.awk's "capture" check).
  candump -d -r 4194304 -L $_args >"$_out" 2>"$_out.err" &
  CANDUMP_PID=$!
  sleep 0.3  # let it bind before traffic starts
  alive "$CANDUMP_PID" || { echo "candump -L$_args did not start:"; cat "$_out.err"; }
}
stop_candump() { stop_pid "${CANDUMP_PID:-}"; CANDUMP_PID=""; }

# scenario_dir NAME: a fresh $VCAN_WORK/NAME.
scenario_dir() {
  rm -rf "${VCAN_WORK:?}/$1"
  mkdir -p "$VCAN_WORK/$1"
  echo "$VCAN_WORK/$1"
}

# make_config SRC DEST KEY=VALUE...: copies a config, replacing @KEY@ placeholders.
make_config() {
  _src=$1 _dest=$2
  shift 2
  cp "$_src" "$_dest"
  for _kv in "$@"; do
    _k=${_kv%%=*} _v=${_kv#*=}
    sed -i "s|@$_k@|$_v|g" "$_dest"
  done
}

# expect_value CONFIG_NAME KEY: a number from configs/<name>.expect.
expect_value() { awk -v k="$2" '$1 == k {print $2; exit}' "$VCAN_CONFIGS/$1.expect"; }

# The operation scenarios' processes. need_teleop sets TELEOPD and SIM, or reports SKIP for
# RESULT_NAME(s) and returns 1.
need_teleop() {
  _missing=""
  TELEOPD=$(need_bin teleopd) || _missing="teleopd"
  SIM=$(need_bin teleop-vcan-sim) || _missing="${_missing:+$_missing and }teleop-vcan-sim"
  need_tool candump || _missing="${_missing:+$_missing and }candump (can-utils)"
  [ -z "$_missing" ] && return 0
  for _r in "$@"; do result "$_r" SKIP "$_missing not built/installed"; done
  return 1
}

# sim_interfaces CONFIG_NAME: the --interface options for teleop-vcan-sim, in config order.
sim_interfaces() {
  case $1 in
    two-bus) echo "--interface $IFACE0 --interface $IFACE1" ;;
    *) echo "--interface $IFACE0" ;;
  esac
}
config_ifaces() { case $1 in two-bus) echo "$IFACE0 $IFACE1" ;; *) echo "$IFACE0" ;; esac; }

# start_run CONFIG_NAME DIR DURATION: candump on the config's interfaces, teleop-vcan-sim, then
# teleopd in the background. The config (DIR/teleopd.yaml) names the interfaces vcan0/vcan1;
# they are rewritten to $IFACE0/$IFACE1. Sets CANDUMP_PID, SIM_PID, DAEMON_PID.
start_run() {
  _cfg=$1 _dir=$2 _duration=$3
  make_config "$VCAN_CONFIGS/$_cfg.yaml" "$_dir/teleopd.yaml" "CANDUMP=$_dir/teleopd-can.log"
  sed -i "s/interface: vcan0/interface: $IFACE0/; s/interface: vcan1/interface: $IFACE1/" "$_dir/teleopd.yaml"
  # shellcheck disable=SC2046
  start_candump "$_dir/capture.log" $(config_ifaces "$_cfg")
  # shellcheck disable=SC2046
  "$SIM" --config "$_dir/teleopd.yaml" $(sim_interfaces "$_cfg") >"$_dir/sim.log" 2>&1 &
  SIM_PID=$!
  wait_for_line "$_dir/sim.log" 'emulating' 20 || echo "teleop-vcan-sim did not say 'emulating' within 20 s"
  echo "running: $TELEOPD --config $_dir/teleopd.yaml --duration $_duration --summary $_dir/summary.json"
  "$TELEOPD" --config "$_dir/teleopd.yaml" --duration "$_duration" --summary "$_dir/summary.json" \
    >"$_dir/teleopd.log" 2>&1 &
  DAEMON_PID=$!
}

# wait_operation DIR NODE... : until the capture shows RPDO1 with controlword 0x0F for every node
# (teleopd's cycle owns the drives). 0 when it did within 60 s; 1 at once when teleopd ended.
wait_operation() {
  _d=$1
  shift
  _n=600
  while [ "$_n" -gt 0 ]; do
    _all=1
    for _node in "$@"; do
      grep -q " $(printf '%03X' $((0x200 + _node)))#0F00" "$_d/capture.log" 2>/dev/null || { _all=0; break; }
    done
    [ "$_all" -eq 1 ] && return 0
    alive "$DAEMON_PID" || { echo "teleopd ended before operation"; return 1; }
    sleep 0.1
    _n=$((_n - 1))
  done
  return 1
}

# end_run DIR: stops what start_run started (teleopd is normally gone by then).
end_run() {
  stop_pid "${DAEMON_PID:-}"
  stop_pid "${SIM_PID:-}"
  sleep 0.2
  stop_candump
  DAEMON_PID="" SIM_PID=""
}

# wait_daemon SECONDS: waits for teleopd to end by itself; sets DAEMON_RC (its exit status, or
# 124 when it was still running and had to be stopped).
wait_daemon() {
  if wait_gone "$DAEMON_PID" "$1"; then
    wait "$DAEMON_PID" 2>/dev/null
    DAEMON_RC=$?
  else
    stop_pid "$DAEMON_PID"
    DAEMON_RC=124
  fi
  DAEMON_PID=""
}

# host_stalled LOG DEADLINE_MS: 0 when the teleopd whose output is LOG was stopped by a drive's
# RPDO deadline (EMCY 0x8250) or SYNC monitor (0xFF01), the last stall teleopd logged before its
# safe stop ("stall at cycle N: L ms, OWNER's: ...", stall_account.hpp) lasted at least
# DEADLINE_MS, and its evidence gives it to the host: run delay (the thread runnable and not
# running) or a late wake-up from an intended wait (the VM stood still). The drives did what they
# must; what the scenario tests did not happen. A stall that the evidence gives teleopd (its CPU
# time, blocking outside its waits) is not excused: it returns 1, with HOST_STALL saying why, for
# the failure. There is no whole-run fallback: without such a stall line, no excuse. And one run
# again per tier run at most (VCAN_WORK/retries): a second stall fails. Sets HOST_STALL to a
# sentence with the evidence (set_aside_stalled adds the emulator's fault lines, with how late it
# polled itself: the whole VM stood still when that is as long).
host_stalled() {
  HOST_STALL=""
  _last=$(grep '^teleopd: .*wake-up latency' "$1" 2>/dev/null | tail -n 1)
  case $_last in *"stopped: "*0x8250*|*"stopped: "*0xFF01*) ;; *) return 1 ;; esac
  # The last stall up to the first stop's cycle N: the account logs a cycle's stall at its end,
  # so the stall of the cycle that saw the drives' fault comes after "-> safe_stop at cycle N".
  _stall=$(awk 'NR == FNR { if (stop == "" && /-> safe_stop at cycle/) stop = $NF + 0; next }
    stop != "" && /stall at cycle/ { c = $0; sub(/.*stall at cycle /, "", c); if (c + 0 <= stop) line = $0 }
    END {print line}' "$1" "$1")
  [ -n "$_stall" ] || return 1
  _ms=$(echo "$_stall" | sed -n 's/.*stall at cycle [0-9]*: \([0-9.]*\) ms.*/\1/p')
  # The drives see the RPDO gap: the period plus the stall (a cycle woken L late sends its RPDOs
  # a period plus L after the last), so a stall of at least the deadline less one period is one.
  awk -v m="${_ms:-0}" -v d="$2" -v p="$(awk -v r="${VCAN_RATE_HZ:-1000}" 'BEGIN{print 1000 / r}')" \
    'BEGIN{exit !(m + p >= d)}' || return 1
  _evidence=${_stall#*stall at cycle }
  case $_stall in
    *", host's:"*) ;;
    *) HOST_STALL="the stall that stopped the drives was teleopd's own, not the host's: $_evidence"; return 1 ;;
  esac
  _retries=$(cat "$VCAN_WORK/retries" 2>/dev/null || echo 0)
  if [ "$_retries" -ge 1 ]; then
    HOST_STALL="a host stall ($_evidence), but this tier run has already been run again once"
    return 1
  fi
  echo $((_retries + 1)) >"$VCAN_WORK/retries"
  HOST_STALL="a stall of the host stopped the drives (${_last##*stopped: }): cycle $_evidence, with the period past their $2 ms deadline"
}

# set_aside_stalled NAME DIR: after host_stalled, the line that says so (VCAN-RETRY), the
# emulator's fault lines (how late it polled itself: the whole VM stood still, or teleopd alone),
# and DIR moved to DIR.stalled, out of the way of the run again.
set_aside_stalled() {
  echo "VCAN-RETRY $1: $HOST_STALL"
  grep 'fault:' "$2/sim.log" 2>/dev/null | sed 's/^/  | /'
  show "$2/teleopd.log" "teleopd output of the run set aside"
  rm -rf "$2.stalled" && mv "$2" "$2.stalled"
}

# plant_passivity DIR BOUND_J: the run's passivity on the plant's truth (teleop-vcan-sim's books,
# printed as it ends): the energy the devices delivered net (energy_audit.hpp, the formula of
# every rig), less the tank's initial energy, at most BOUND_J; and that bound smaller than what it
# guards: the friction the slave dissipated in the run (the energy the tank may reclaim) is
# larger. Sets PASSIVITY_WHY (failures, "; "-separated) and PASSIVITY_DETAIL.
plant_passivity() {
  _d=$1 _bound=$2 PASSIVITY_WHY="" PASSIVITY_DETAIL=""
  _energy=$(grep 'plant energy:' "$_d/sim.log" | tail -n1)
  [ -n "$_energy" ] || { PASSIVITY_WHY="teleop-vcan-sim reported no plant energy; "; return; }
  _initial=$(sed -n 's/^ *initial_energy: *\([0-9.e+-]*\).*/\1/p' "$_d/teleopd.yaml" | head -n1)
  _delivered=$(echo "$_energy" | sed 's/.*delivered net max \([-0-9.e+]*\) J.*/\1/')
  _dissipated=$(echo "$_energy" | sed 's/.*slave friction dissipated \([-0-9.e+]*\) J.*/\1/')
  _out=$(awk -v delivered="$_delivered" -v initial="$_initial" -v f="$_dissipated" -v b="$_bound" 'BEGIN {
    created = delivered - initial
    if (!(created <= b)) printf "energy created %.4f J (delivered net %.4f J - tank %.4f J at the start) > %.4f J; ", created, delivered, initial, b
    if (!(f > b)) printf "friction dissipated %.4f J, not above the bound %.4f J it guards (the slave hardly moved); ", f, b
    printf "\nenergy created %.4f J <= %.4f J < friction dissipated %.4f J\n", created, b, f }')
  PASSIVITY_WHY=$(echo "$_out" | sed -n 1p)
  PASSIVITY_DETAIL=$(echo "$_out" | sed -n 2p)
}

# plant_checks DIR: an operation run's plant truth (teleop-vcan-sim's last lines):
#   - passivity (plant_passivity), within VCAN_CREATED_BOUND_J (5 mJ: the encoder noise's share
#     of the books);
#   - the stall reserve's claim: the slave never accelerated beyond safety.max_acceleration;
#   - motion: the same configuration in virtual time (teleopd --virtual-time for the run's plant
#     time). The run's start-up takes more plant time under TCG, so operation begins at another
#     phase of the user's sinusoid: figures are taken per metre of the master's path. The slave's
#     path and its friction dissipated, per metre of the master's, within VCAN_MOTION_TOLERANCE
#     (0.5: 50 %) of virtual time's; the tracking error's RMS within that plus 10 mm; and in
#     virtual time the slave follows: its path at least half the master's. The run falls short
#     by about 1.2 times its fraction of held cycles (below); a slave the limiter stills falls
#     short by 90 % and more (a_max 50 at the VM's deadline: -95 %).
#     Virtual time holds no sample; a run that held its feedback in more than VCAN_MOTION_MAX_HELD
#     (0.3) of its running cycles (summary: missed_feedback / running_cycles) books each of those
#     at its worst case, and its slave is slower by design: its motion is reported, not compared,
#     and the result line says so (run-all counts the runs compared).
#     Measured at 125 Hz, friction per metre of the master's against virtual time: -22 % and
#     -28 % with 26 % and 22 % of the cycles held (a loaded VM), -33 % with 28 % held (CI under
#     stress-ng --cpu 1; its two-bus run held 59 % and was not compared).
# Sets PLANT_WHY (failures, "; "-separated, empty when none) and PLANT_DETAIL (the figures).
: "${VCAN_CREATED_BOUND_J:=0.005}"
: "${VCAN_MOTION_TOLERANCE:=0.5}"
: "${VCAN_MOTION_MAX_HELD:=0.3}"
plant_checks() {
  _d=$1
  plant_passivity "$_d" "$VCAN_CREATED_BOUND_J"
  PLANT_WHY=$PASSIVITY_WHY PLANT_DETAIL=""
  _truth=$(grep 'teleop-vcan-sim: in operation' "$_d/sim.log" | tail -n1)
  [ -n "$_truth" ] || { PLANT_WHY="${PLANT_WHY}teleop-vcan-sim reported no operation truth; "; return; }
  _yaml=$_d/teleopd.yaml
  _amax=$(sed -n 's/^ *max_acceleration: *\([0-9.e+-]*\).*/\1/p' "$_yaml" | head -n1)
  _plant_time=$(grep 'plant energy:' "$_d/sim.log" | tail -n1 | sed 's/.*plant time \([0-9.]*\) s.*/\1/')
  "$TELEOPD" --virtual-time --config "$_yaml" --duration "$_plant_time" >"$_d/virtual-time.log" 2>&1 ||
    PLANT_WHY="${PLANT_WHY}teleopd --virtual-time exit status $?; "
  _twin=$(grep 'teleopd: virtual time' "$_d/virtual-time.log" | tail -n1)
  [ -n "$_twin" ] || { PLANT_WHY="${PLANT_WHY}teleopd --virtual-time printed no figures"; return; }
  # "in operation T s of plant time: tracking error rms R m (max M m), slave friction dissipated
  # F J, slave travel P m (master Q m), slave acceleration max A m/s2": the same words from both.
  _fig() { echo "$1" | sed -n 's/.*in operation \([0-9.]*\) s.*rms \([0-9.e+-]*\) m.*dissipated \([0-9.e+-]*\) J, slave travel \([0-9.e+-]*\) m (master \([0-9.e+-]*\) m), slave acceleration max \([0-9.e+-]*\) m.*/\1 \2 \3 \4 \5 \6/p'; }
  # Plain awk (busybox's in the VM: no math functions).
  _held=$(json_get "$_d/summary.json" missed_feedback) _running=$(json_get "$_d/summary.json" running_cycles)
  _out=$(awk -v run="$(_fig "$_truth")" -v twin="$(_fig "$_twin")" -v amax="$_amax" -v tol="$VCAN_MOTION_TOLERANCE" \
    -v held="${_held:-0}" -v running="${_running:-0}" -v max_held="$VCAN_MOTION_MAX_HELD" '
    function within(a, b, t, extra) { return a >= b * (1 - t) - extra && a <= b * (1 + t) + extra }
    BEGIN {
      if (split(run, r, " ") != 6 || split(twin, v, " ") != 6) { print "the operation figures could not be read"; print ""; exit }
      why = ""
      if (r[1] + 0 <= 0) why = why "no time in operation; "
      if (!(r[6] <= amax)) why = why sprintf("slave acceleration max %.1f m/s2 beyond safety.max_acceleration %s (the stall reserve assumed it); ", r[6], amax)
      if (!(v[4] >= 0.5 * v[5])) why = why sprintf("in virtual time the slave travels %.3f m, under half the master %.3f m; ", v[4], v[5])
      held_fraction = running > 0 ? held / running : 1
      compared = held_fraction <= max_held
      if (!(r[5] > 0 && v[5] > 0)) why = why "the master did not move; "
      else if (compared) {
        fr = r[3] / r[5]; fv = v[3] / v[5]; pr = r[4] / r[5]; pv = v[4] / v[5]
        if (!within(fr, fv, tol, 0)) why = why sprintf("friction dissipated %.3f J per metre of the master, virtual time %.3f (tolerance %.0f %%); ", fr, fv, 100 * tol)
        if (!within(pr, pv, tol, 0)) why = why sprintf("slave path %.3f m per metre of the master, virtual time %.3f (tolerance %.0f %%); ", pr, pv, 100 * tol)
      }
      if (compared && !within(r[2], v[2], tol, 0.010)) why = why sprintf("tracking error rms %.1f mm, virtual time %.1f mm (tolerance %.0f %% + 10 mm); ", 1e3 * r[2], 1e3 * v[2], 100 * tol)
      printf "%s\n", why
      printf "motion %s (%d of %d running cycles held their feedback): ", compared ? "compared with virtual time" : sprintf("NOT compared, more than %.0f %% held", 100 * max_held), held, running
      printf "in operation %.2f s (virtual time %.2f s): friction dissipated %.4f J (virtual time %.4f J), slave travel %.3f m (%.3f m) of the master %.3f m (%.3f m), tracking error rms %.1f mm (%.1f mm), slave acceleration max %.1f m/s2 (%.1f; bound %s)\n", r[1], v[1], r[3], v[3], r[4], v[4], r[5], v[5], 1e3 * r[2], 1e3 * v[2], r[6], v[6], amax
    }')
  [ -n "$(echo "$_out" | sed -n 2p)" ] || PLANT_WHY="${PLANT_WHY}the motion check gave no figures; "
  PLANT_WHY="$PLANT_WHY$(echo "$_out" | sed -n 1p)"
  PLANT_DETAIL="$(echo "$_out" | sed -n 2p); $PASSIVITY_DETAIL"
}

# show_run DIR: everything of a run, for a failure.
show_run() {
  show "$1/teleopd.log" "teleopd output"
  show "$1/sim.log" "teleop-vcan-sim output"
  show "$1/summary.json" "teleopd --summary"
  [ -f "$1/capture.log" ] && echo "  capture: $(wc -l <"$1/capture.log") frames in $1/capture.log"
  show "$1/capture.log.err" "candump stderr"
}
