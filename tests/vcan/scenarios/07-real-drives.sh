#!/bin/sh
# VCAN-RESULTS: real-drives-eds real-drives-tolerated real-drives-refused   (declared: run-all fails a name without a result line)
# Scenario 7 (issue 12): teleopd against emulated drives that behave like real ones, one quirk per
# drive (sim.drives in configs/real-drives.yaml), and an `eds:` file written by the emulator.
#   real-drives-eds        teleop-vcan-sim --write-eds DIR writes node-1.eds; `teleopd --check-config`
#                          accepts the master axis with eds:, identity: and an sdo: entry against it,
#                          and refuses an sdo: entry the EDS lacks, naming the config's line
#   real-drives-tolerated  two runs to a clean stop: status bits that are no failures (master) and
#                          slow transitions (slave); a late boot-up (master) and a fault at power-on
#                          that one fault reset clears (slave); the master with eds/identity/sdo
#   real-drives-refused    one run per quirk, each a start-up failure whose message names the
#                          cause: remote bit clear, STO (voltage missing), no CST, a fault at
#                          power-on that stays (0x603F in words), a wrong identity
. "$(dirname "$0")/common.sh"
need_teleop real-drives-eds real-drives-tolerated real-drives-refused || exit 0

# render DIR MASTER_EXTRA SIM_DRIVES: the config into DIR/teleopd.yaml with the placeholders
# filled in. run_with DIR MASTER_EXTRA SIM_DRIVES DURATION: then start_run's processes on it
# (sets CANDUMP_PID, SIM_PID, DAEMON_PID).
render() {
  make_config "$VCAN_CONFIGS/real-drives.yaml" "$1/teleopd.yaml" "CANDUMP=$1/teleopd-can.log" \
    "MASTER_EXTRA=$2" "SIM_DRIVES=$3"
  sed -i "s/interface: vcan0/interface: $IFACE0/" "$1/teleopd.yaml"
  # The refusals that wait (STO, remote) come after the state timeout: a short one keeps the other
  # drive, enabled meanwhile, from sitting out seconds of TCG gaps against its RPDO deadline.
  [ -z "${STATE_TIMEOUT_MS:-}" ] || sed -i "s/state_timeout_ms: [0-9]*/state_timeout_ms: $STATE_TIMEOUT_MS/" "$1/teleopd.yaml"
}
run_with() {
  render "$1" "$2" "$3"
  start_candump "$1/capture.log" "$IFACE0"
  "$SIM" --config "$1/teleopd.yaml" --interface "$IFACE0" >"$1/sim.log" 2>&1 &
  SIM_PID=$!
  wait_for_line "$1/sim.log" 'emulating' 20 || echo "teleop-vcan-sim did not say 'emulating' within 20 s"
  "$TELEOPD" --config "$1/teleopd.yaml" --duration "$4" --summary "$1/summary.json" >"$1/teleopd.log" 2>&1 &
  DAEMON_PID=$!
}

# The emulated master's identity; the checked config expects it.
IDENTITY_SIM="identity: {vendor: 0x9A, product: 0x402, revision: 0x10000, serial: 7}"
IDENTITY_CFG="identity: {vendor: 0x9A, product: 0x402, serial: 7}"
# 0x6072 max torque (CiA 402, rw UNSIGNED16): written at boot, read back.
SDO_CFG="sdo: [{index: 0x6072, sub: 0, type: u16, value: 900}]"

# ---- the EDS ---------------------------------------------------------------------------------------
dir=$(scenario_dir real-drives-eds)
render "$dir" "" "{node: 1, $IDENTITY_SIM}"
mkdir -p "$dir/eds"
why=""
"$SIM" --config "$dir/teleopd.yaml" --write-eds "$dir/eds" >"$dir/write-eds.log" 2>&1 || why="--write-eds exit status $?; "
[ -s "$dir/eds/node-1.eds" ] || why="${why}no $dir/eds/node-1.eds; "
[ -s "$dir/eds/node-2.eds" ] || why="${why}no $dir/eds/node-2.eds; "
EDS_MASTER="$dir/eds/node-1.eds"
mkdir -p "$dir/good" "$dir/bad"
render "$dir/good" ", eds: $EDS_MASTER, $IDENTITY_CFG, $SDO_CFG" "{node: 1, $IDENTITY_SIM}"
"$TELEOPD" --check-config "$dir/good/teleopd.yaml" >"$dir/good/check.log" 2>&1 || why="${why}--check-config refused the matching EDS; "
grep -q 'master axis 0: .*node-1.eds: PDO mapping and 1 sdo entries match the EDS' "$dir/good/check.log" ||
  why="${why}--check-config did not report the EDS match; "
render "$dir/bad" ", eds: $EDS_MASTER, sdo: [{index: 0x2FFF, sub: 0, type: u8, value: 1}]" "{node: 1, $IDENTITY_SIM}"
if "$TELEOPD" --check-config "$dir/bad/teleopd.yaml" >"$dir/bad/check.log" 2>&1; then
  why="${why}--check-config accepted an sdo entry the EDS lacks; "
fi
# file:line:col of the config, the key path, the object, the EDS.
grep -q "teleopd.yaml:[0-9]*:[0-9]*: devices.master.axes\[0\].sdo\[0\]: found 0x2FFF:00 UNSIGNED8 = 1, expected an object of .*node-1.eds" \
  "$dir/bad/check.log" || why="${why}the refusal does not name the entry's line and the EDS; "
if [ -z "$why" ]; then
  result real-drives-eds PASS "emulator EDS $(wc -l <"$EDS_MASTER") lines; matching config accepted, missing object refused: $(head -c 160 "$dir/bad/check.log")"
else
  show "$dir/write-eds.log" "teleop-vcan-sim --write-eds"
  show "$dir/good/check.log" "--check-config (matching)"
  show "$dir/bad/check.log" "--check-config (missing object)"
  result real-drives-eds FAIL "${why%; }"
fi

# ---- tolerated quirks: a clean run each ------------------------------------------------------------
tolerated() {  # tolerated NAME SIM_DRIVES
  d=$(scenario_dir "real-drives-$1")
  run_with "$d" ", eds: $EDS_MASTER, $IDENTITY_CFG, $SDO_CFG" "$2" "$VCAN_DURATION"
  wait_daemon $((VCAN_DURATION + 90))
  end_run "$d"
  state=$(json_get "$d/summary.json" state 2>/dev/null)
  cause=$(json_get "$d/summary.json" stop_cause 2>/dev/null)
  running=$(json_get "$d/summary.json" running_cycles 2>/dev/null)
  if [ "$DAEMON_RC" -eq 0 ] && [ "$state" = stopped ] && [ "$cause" = shutdown ]; then
    tolerated_ok="${tolerated_ok}$1: $running cycles running, clean stop; "
  elif grep -q 'all drives in operation enabled: running' "$d/teleopd.log" && [ "${running:-0}" -gt 0 ] &&
    ! echo "$cause" | grep -q 'node [0-9]'; then
    # The drives came up and none failed; the run ended for a reason of the control loop (a TCG
    # VM far below the rate runs the tank dry): the quirks were tolerated, said as it was.
    tolerated_ok="${tolerated_ok}$1: $running cycles running, then stopped by '$cause' (no drive failed); "
  else
    show_run "$d"
    tolerated_bad="${tolerated_bad}$1: teleopd status $DAEMON_RC, state '$state', stop_cause '$cause'; "
  fi
}
tolerated_ok="" tolerated_bad=""
tolerated status-bits-slow "{node: 1, $IDENTITY_SIM, quirks: {warning_toggle: true, manufacturer_bits: true, target_reached: true, internal_limit: true}}, {node: 2, quirks: {slow_transitions_ms: 150}}"
tolerated late-boot-fault "{node: 1, $IDENTITY_SIM, quirks: {late_boot_ms: 600}}, {node: 2, quirks: {fault_at_power_on: 0x7121, fault_clearable: true}}"
if [ -z "$tolerated_bad" ]; then
  result real-drives-tolerated PASS "${tolerated_ok%; }"
else
  result real-drives-tolerated FAIL "${tolerated_bad%; }"
fi

# ---- refused quirks: a start-up failure each, named ----------------------------------------------
refused_bad="" refused_ok=""
STATE_TIMEOUT_MS=300
refused() {  # refused NAME MASTER_EXTRA SIM_DRIVES EXPECTED_TEXT
  d=$(scenario_dir "real-drives-$1")
  run_with "$d" "$2" "$3" 20
  wait_daemon 60
  end_run "$d"
  line=$(grep -F "$4" "$d/teleopd.log" | head -n1)
  if [ "$DAEMON_RC" -ne 0 ] && [ "$DAEMON_RC" -ne 124 ] && [ -n "$line" ]; then
    refused_ok="${refused_ok}$1 ok; "
    echo "$1: $line"
  else
    show_run "$d"
    refused_bad="${refused_bad}$1: teleopd status $DAEMON_RC, no '$4' in its log; "
  fi
}
refused remote-clear "" "{node: 1, quirks: {remote_clear: true}}" "not under network control"
refused sto "" "{node: 1, quirks: {voltage_missing: true}}" "STO (safe torque off) is active"
refused no-cst "" "{node: 1, quirks: {no_cst: true}}" "does not support cyclic synchronous torque (cst)"
refused fault-at-power-on "" "{node: 2, quirks: {fault_at_power_on: 0x7121}}" "error code (0x603F) 0x7121 motor blocked"
refused identity ", $IDENTITY_CFG" "{node: 1, identity: {vendor: 0x9B}}" "identity vendor (0x1018:01): expected 0x0000009A, found 0x0000009B"
if [ -z "$refused_bad" ]; then
  result real-drives-refused PASS "${refused_ok%; }"
else
  result real-drives-refused FAIL "${refused_bad%; }"
fi
