#!/usr/bin/env bash
# teleopd scan and sdo as an operator runs them, on the in-process emulator of a config (paper-sim
# with a real drive's identity on the slave, which its axis expects):
#   1. teleop-vcan-sim --write-eds into a directory that does not exist yet: created;
#   2. scan lists the two drives and the force sensor, with identity, name and modes, and the fit;
#   3. sdo read of 0x1018:1-3, 0x1008 and 0x6502 returns what the EDS of the same node says;
#   4. a segmented write (the emulator's label 0x2002), an abort in words (exit 1), a bad value
#      refused before any bus (exit 2);
#   5. while a teleopd run holds the config's buses, scan and sdo are refused naming its pid;
#      a SocketCAN interface whose lock is held (as a run holds it) is refused before the socket.
#   bringup_cli.sh TELEOPD TELEOP_VCAN_SIM REPO_ROOT
set -euo pipefail
teleopd=$(realpath "$1")
sim=$(realpath "$2")
root=$3
work=$(realpath "$(mktemp -d)")
export TELEOPD_LOCK_DIR=$work/locks
run=""
cleanup() { [ -n "$run" ] && kill -9 "$run" 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
fail() { echo "FAILED: $*"; for f in "$work"/*.out "$work"/*.err; do [ -s "$f" ] && { echo "--- $f"; cat "$f"; }; done; exit 1; }

# The slave drive says it is vendor 0xFB's product 0x63050000; the slave axis expects vendor 0xFB.
sed -e 's|^\(  *status_socket:\).*|\1 ""|' \
    -e 's|^\(  encoder: .*\)$|\1\n  drives: [{node: 2, identity: {vendor: 0xFB, product: 0x63050000, revision: 0x20001, serial: 1234}}]|' \
    -e 's|- {bus: sim0, node: 2, |- {bus: sim0, node: 2, identity: {vendor: 0xFB}, |' \
    -f "$root/tests/integration/stall-tolerant.sed" \
    "$root/config/examples/paper-sim.yaml" > "$work/config.yaml"
grep -q "drives: \[{node: 2" "$work/config.yaml" || fail "sim.drives not added to the config"
grep -q "node: 2, identity: {vendor: 0xFB}" "$work/config.yaml" || fail "the slave axis's identity not added"
cfg=$work/config.yaml

# 1. The EDS, into a directory that is not there yet.
"$sim" --config "$cfg" --write-eds "$work/new/eds" >"$work/eds.out" 2>"$work/eds.err" ||
  fail "--write-eds into a missing directory failed"
eds=$work/new/eds/node-2.eds
[ -s "$eds" ] || fail "no $eds"
echo "ok: --write-eds created $work/new/eds"

# 2. The scan.
"$teleopd" scan --config "$cfg" >"$work/scan.out" 2>"$work/scan.err" || fail "scan: exit status $?"
expect() { grep -qF -- "$1" "$work/scan.out" || fail "scan: no line '$1'"; }
expect "node ids 1-127 probed (SDO upload of 0x1000, timeout 100 ms)"
expect ", 3 nodes answered"
expect "node 1: CiA 402 drive, device type 0x00020192 (profile 402)"
expect "node 2: CiA 402 drive, device type 0x00020192 (profile 402)"
expect "  identity: vendor 0x000000FB, product 0x63050000, revision 0x00020001, serial 0x000004D2"
expect '  name: "teleop emulated CiA 402 drive"'
expect "  modes: cyclic synchronous torque (cst) (0x00000200)"
expect "  nmt: pre-operational (boot-up heard), heartbeat off (0x1017 = 0)"
expect "  config: slave axis 0: fits (CiA 402, cyclic synchronous torque (cst) supported, identity as configured: vendor)"
expect "node 10: not a CiA 402 drive: no device type (SDO read 0x1000:00 refused: abort 0x06020000 object does not exist in the object dictionary)"
[ "$(grep -c '^node ' "$work/scan.out")" -eq 3 ] || fail "scan: not exactly 3 nodes listed"
echo "ok: scan lists nodes 1, 2 (with identity, name, modes, fit) and 10"

# 3. sdo read against the EDS of the same node.
read_value() {  # INDEX SUB [TYPE]: the value= field
  local out
  out=$("$teleopd" sdo read --config "$cfg" --node 2 --index "$1" --sub "$2" ${3:+--type "$3"}) ||
    fail "sdo read $1:$2: exit status $?: $out"
  sed -n 's/.* value=\(.*\) hex=.*/\1/p; s/.* value=\("[^"]*"\) .*/\1/p' <<<"$out"
}
eds_key() { sed -n "s/^$1=//p" "$eds" | tr -d '\r' | head -1; }
for pair in "1 VendorNumber" "2 ProductNumber" "3 RevisionNumber"; do
  set -- $pair
  from_eds=$(( $(eds_key "$2") ))
  from_node=$(read_value 0x1018 "$1")
  [ "$from_node" = "$from_eds" ] || fail "0x1018:$1: sdo read gives '$from_node', the EDS's $2 $from_eds"
done
modes_eds=$(( $(sed -n '/^\[6502\]/,/^$/s/^DefaultValue=//p' "$eds" | tr -d '\r') ))
modes_node=$(read_value 0x6502 0)
[ "$modes_node" = "$modes_eds" ] || fail "0x6502: sdo read gives '$modes_node', the EDS $modes_eds"
name_node=$(read_value 0x1008 0 str)
[ "$name_node" = "\"$(eds_key ProductName)\"" ] || fail "0x1008: sdo read gives $name_node, the EDS's ProductName '$(eds_key ProductName)'"
echo "ok: sdo read of 0x1018:1-3, 0x6502 ($modes_node), 0x1008 ($name_node) = the EDS of node 2"

# 4. Aborts in words, and a bad value refused before any bus.
set +e
"$teleopd" sdo read --config "$cfg" --node 2 --index 0x2000 >"$work/abort.out" 2>"$work/abort.err"
rc=$?
"$teleopd" sdo write --config "$cfg" --node 2 --index 0x6072 --type u16 70000 >"$work/bad.out" 2>"$work/bad.err"
rc_bad=$?
set -e
"$teleopd" sdo write --config "$cfg" --node 2 --index 0x2002 --type str "left arm" >"$work/label.out" 2>"$work/label.err" ||
  fail "sdo write of the label 0x2002: exit status $?"
grep -qx 'write node=2 index=0x2002 sub=0 result=ok type=str value="left arm" bytes=8 transfer=segmented' "$work/label.out" ||
  fail "the label's write line"
[ "$rc" -eq 1 ] || fail "sdo read of a missing object: exit status $rc, expected 1"
grep -qx 'read node=2 index=0x2000 sub=0 result=abort abort=0x06020000 reason="object does not exist in the object dictionary"' \
  "$work/abort.out" || fail "no abort line in words"
[ "$rc_bad" -eq 2 ] || fail "sdo write of 70000 as u16: exit status $rc_bad, expected 2"
grep -qF "VALUE: found '70000', expected an integer of type u16 (0..65535" "$work/bad.err" || fail "no range message"
[ ! -e "$TELEOPD_LOCK_DIR" ] || [ -z "$(ls -A "$TELEOPD_LOCK_DIR")" ] || fail "a refused value left a lock behind"
echo "ok: a segmented write of the label; abort in words (exit 1); a bad value refused with its range (exit 2)"

# 5. Refused while a run holds the bus.
"$teleopd" --config "$cfg" --duration 60 --no-status-line >"$work/run.out" 2>"$work/run.err" &
run=$!
for _ in $(seq 200); do
  grep -q "all drives in operation enabled" "$work/run.err" && break
  kill -0 "$run" 2>/dev/null || fail "the run ended before operation"
  sleep 0.1
done
grep -q "all drives in operation enabled" "$work/run.err" || fail "the run did not reach operation"
for cmd in "scan --config $cfg" "sdo read --config $cfg --node 2 --index 0x1000" \
           "sdo write --config $cfg --node 2 --index 0x6072 --type u16 500"; do
  set +e
  # shellcheck disable=SC2086
  "$teleopd" $cmd >"$work/refused.out" 2>"$work/refused.err"
  rc=$?
  set -e
  [ "$rc" -eq 1 ] || fail "'teleopd $cmd' during a run: exit status $rc, expected 1"
  grep -q "is already driven by teleopd pid $run (lock " "$work/refused.err" || fail "'teleopd $cmd': no refusal naming pid $run"
  [ ! -s "$work/refused.out" ] || fail "'teleopd $cmd' printed a result during the run"
done
kill -0 "$run" 2>/dev/null || fail "the run ended when the tools were refused"
echo "ok: scan, sdo read and write refused during the run: $(head -1 "$work/refused.err")"
kill -TERM "$run"
wait "$run" || fail "the run did not stop cleanly"
run=""

# A SocketCAN interface, its lock held as a run holds it (flock, its pid in the file): refused
# before the socket is opened. The control: without the lock the same command gets to the socket.
iface=tlbring0
mkdir -p "$TELEOPD_LOCK_DIR"
exec 9<>"$TELEOPD_LOCK_DIR/$iface.lock"
echo $$ >&9
flock -n 9 || fail "could not take the lock of $iface"
set +e
"$teleopd" sdo read --bus "$iface" --node 1 --index 0x1000 >"$work/iface.out" 2>"$work/iface.err"
rc=$?
set -e
[ "$rc" -eq 1 ] || fail "sdo on a held interface: exit status $rc"
grep -qx "teleopd sdo: $iface is already driven by teleopd pid $$ (lock $TELEOPD_LOCK_DIR/$iface.lock)" "$work/iface.err" ||
  fail "sdo on $iface: not refused naming pid $$"
exec 9>&-
set +e
"$teleopd" sdo read --bus "$iface" --node 1 --index 0x1000 >"$work/iface.out" 2>"$work/iface.err"
set -e
grep -q "$iface" "$work/iface.err" && ! grep -q "already driven" "$work/iface.err" ||
  fail "without the lock, sdo on $iface did not get to the socket"
echo "ok: $iface refused while its lock is held (pid $$); without it: $(head -1 "$work/iface.err")"
