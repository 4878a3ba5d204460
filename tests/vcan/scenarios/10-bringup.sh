#!/bin/sh
# VCAN-RESULTS: bringup-scan bringup-sdo bringup-refused   (declared: run-all fails a name without a result line)
# Scenario 10 (issue 25): the bring-up tools against teleop-vcan-sim on a real vcan, as processes.
#   bringup-scan     `teleopd scan --bus IFACE` lists the emulated nodes (1, 2 and the force
#                    sensor 10) and nothing else; with --config, the master axis fits (the
#                    emulated master says it is vendor 0x9A, which its axis expects)
#   bringup-sdo      `teleopd sdo read` of 0x1018:1-3, 0x6502 and 0x1008 (segmented) returns what
#                    the EDS `teleop-vcan-sim --write-eds` wrote for the node; write 0x6072 and
#                    the label 0x2002 (a string: segmented) and read them back; an abort in words
#   bringup-refused  while teleopd runs on the interface, scan and sdo are refused naming its pid
. "$(dirname "$0")/common.sh"
need_teleop bringup-scan bringup-sdo bringup-refused || exit 0

dir=$(scenario_dir bringup)
IDENTITY_SIM="identity: {vendor: 0x9A, product: 0x402, revision: 0x10000, serial: 7}"
make_config "$VCAN_CONFIGS/real-drives.yaml" "$dir/teleopd.yaml" "CANDUMP=$dir/teleopd-can.log" \
  "MASTER_EXTRA=, identity: {vendor: 0x9A}" "SIM_DRIVES={node: 1, $IDENTITY_SIM}"
sed -i "s/interface: vcan0/interface: $IFACE0/" "$dir/teleopd.yaml"
cfg=$dir/teleopd.yaml
"$SIM" --config "$cfg" --write-eds "$dir/eds/new" >"$dir/write-eds.log" 2>&1
eds=$dir/eds/new/node-1.eds
"$SIM" --config "$cfg" --interface "$IFACE0" >"$dir/sim.log" 2>&1 &
SIM_PID=$!
wait_for_line "$dir/sim.log" 'emulating' 20 || echo "teleop-vcan-sim did not say 'emulating' within 20 s"
# The SDO timeout: teleop-vcan-sim answers in milliseconds, TCG gaps take up to ~100 ms.
TIMEOUT=300

# ---- scan ------------------------------------------------------------------------------------
why=""
"$TELEOPD" scan --bus "$IFACE0" --timeout-ms $TIMEOUT >"$dir/scan.log" 2>&1 || why="scan exit status $?; "
"$TELEOPD" scan --config "$cfg" --timeout-ms $TIMEOUT >"$dir/scan-config.log" 2>&1 || why="${why}scan --config exit status $?; "
for line in "node 1: CiA 402 drive, device type 0x00020192 (profile 402)" \
            "  identity: vendor 0x0000009A, product 0x00000402, revision 0x00010000, serial 0x00000007" \
            '  name: "teleop emulated CiA 402 drive"' \
            "  modes: cyclic synchronous torque (cst) (0x00000200)" \
            "node 2: CiA 402 drive" "node 10: not a CiA 402 drive"; do
  grep -qF -- "$line" "$dir/scan.log" || why="${why}no line '$line'; "
done
[ "$(grep -c '^node ' "$dir/scan.log")" -eq 3 ] || why="${why}$(grep -c '^node ' "$dir/scan.log") nodes listed, not 3; "
grep -qF "  config: master axis 0: fits (CiA 402, cyclic synchronous torque (cst) supported, identity as configured: vendor)" \
  "$dir/scan-config.log" || why="${why}scan --config: the master axis does not fit; "
if [ -z "$why" ]; then
  result bringup-scan PASS "nodes 1, 2, 10 with identity and modes; $(head -1 "$dir/scan.log" | sed 's/.*probed/probed/')"
else
  show "$dir/scan.log" "teleopd scan"
  show "$dir/scan-config.log" "teleopd scan --config"
  result bringup-scan FAIL "$why"
fi

# ---- sdo -------------------------------------------------------------------------------------
why=""
# sdo_value INDEX SUB [TYPE]: the value= field of a read of node 1 (a string keeps its quotes).
sdo_value() {
  "$TELEOPD" sdo read --bus "$IFACE0" --timeout-ms $TIMEOUT --node 1 --index "$1" --sub "$2" ${3:+--type "$3"} \
    >>"$dir/sdo.log" 2>&1 || { echo "sdo read $1:$2 failed"; return 0; }
  tail -n 1 "$dir/sdo.log" | sed -n 's/.* value=\(.*\) hex=.*/\1/p; s/.* value=\("[^"]*"\) .*/\1/p'
}
eds_key() { sed -n "s/^$1=//p" "$eds" | tr -d '\r' | head -n 1; }
[ -s "$eds" ] || why="no $eds (--write-eds into a missing directory); "
if [ -z "$why" ]; then
  for pair in "1 VendorNumber" "2 ProductNumber" "3 RevisionNumber"; do
    sub=${pair% *} key=${pair#* }
    want=$(($(eds_key "$key")))
    got=$(sdo_value 0x1018 "$sub")
    [ "$got" = "$want" ] || why="${why}0x1018:$sub read '$got', the EDS's $key $want; "
  done
  want=$(($(sed -n '/^\[6502\]/,/^$/s/^DefaultValue=//p' "$eds" | tr -d '\r')))
  got=$(sdo_value 0x6502 0)
  [ "$got" = "$want" ] || why="${why}0x6502 read '$got', the EDS $want; "
  got=$(sdo_value 0x1008 0 str)
  [ "$got" = "\"$(eds_key ProductName)\"" ] || why="${why}0x1008 read $got, the EDS's ProductName '$(eds_key ProductName)'; "
  grep -q 'index=0x1008 .* transfer=segmented' "$dir/sdo.log" || why="${why}0x1008 not read segmented; "
fi
before=$(sdo_value 0x6072 0 u16)
"$TELEOPD" sdo write --bus "$IFACE0" --timeout-ms $TIMEOUT --node 1 --index 0x6072 --type u16 1234 >>"$dir/sdo.log" 2>&1 ||
  why="${why}write 0x6072 exit status $?; "
after=$(sdo_value 0x6072 0 u16)
[ "$after" = 1234 ] && [ "$before" != 1234 ] || why="${why}0x6072 read '$before', wrote 1234, read back '$after'; "
# The emulator's writable label 0x2002: a segmented download, read back segmented.
"$TELEOPD" sdo write --bus "$IFACE0" --timeout-ms $TIMEOUT --node 1 --index 0x2002 --type str "left arm, slave side" \
  >>"$dir/sdo.log" 2>&1 || why="${why}write 0x2002 exit status $?; "
grep -q 'write node=1 index=0x2002 .*result=ok .*transfer=segmented' "$dir/sdo.log" || why="${why}0x2002 not written segmented; "
label=$(sdo_value 0x2002 0 str)
[ "$label" = '"left arm, slave side"' ] || why="${why}0x2002 read back $label; "
"$TELEOPD" sdo read --bus "$IFACE0" --timeout-ms $TIMEOUT --node 1 --index 0x2000 >>"$dir/sdo.log" 2>&1
rc=$?
[ "$rc" -eq 1 ] || why="${why}read of 0x2000: exit status $rc, not 1; "
grep -qF 'result=abort abort=0x06020000 reason="object does not exist in the object dictionary"' "$dir/sdo.log" ||
  why="${why}no abort in words; "
if [ -z "$why" ]; then
  result bringup-sdo PASS "0x1018:1-3, 0x6502, 0x1008 as the EDS; 0x6072 $before -> 1234 and 0x2002 $label (segmented) round trips; abort in words"
else
  show "$dir/sdo.log" "teleopd sdo"
  show "$dir/write-eds.log" "teleop-vcan-sim --write-eds"
  result bringup-sdo FAIL "$why"
fi

# ---- refused while teleopd runs ----------------------------------------------------------------
why=""
"$TELEOPD" --config "$cfg" --duration 60 --no-status-line >"$dir/teleopd.log" 2>&1 &
DAEMON_PID=$!
wait_for_line "$dir/teleopd.log" 'all drives in operation enabled|instance lock|cannot|failed' 60 ||
  why="teleopd did not reach operation; "
alive "$DAEMON_PID" || why="${why}teleopd ended before the tools ran; "
if [ -z "$why" ]; then
  for cmd in scan "sdo read --node 1 --index 0x1000" "sdo write --node 1 --index 0x6072 --type u16 10"; do
    # shellcheck disable=SC2086
    "$TELEOPD" $cmd --bus "$IFACE0" >"$dir/refused.log" 2>&1
    rc=$?
    [ "$rc" -eq 1 ] || why="${why}'$cmd' exit status $rc during the run; "
    grep -q "$IFACE0 is already driven by teleopd pid $DAEMON_PID (lock " "$dir/refused.log" ||
      why="${why}'$cmd' not refused naming pid $DAEMON_PID: $(head -n 1 "$dir/refused.log"); "
  done
  alive "$DAEMON_PID" || why="${why}teleopd ended when the tools were refused; "
fi
stop_pid "$DAEMON_PID"
DAEMON_PID=""
stop_pid "$SIM_PID"
if [ -z "$why" ]; then
  result bringup-refused PASS "scan, sdo read and write refused: $(head -n 1 "$dir/refused.log")"
else
  show "$dir/teleopd.log" "teleopd"
  result bringup-refused FAIL "$why"
fi
