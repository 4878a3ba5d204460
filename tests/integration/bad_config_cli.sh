#!/usr/bin/env bash
# README: "A bad config never touches a bus." teleopd (a run, and teleopd calibrate) on each file of
# the bad-config corpus and on lab-2dof.yaml without a slave axis's gear_ratio (real buses can0 and
# can1): exit status 1 with the config's error, and no bus touched. Touching one is, as strace
# shows it: a CAN socket, an interface asked for by name (ioctl ifr_name=), or an instance lock
# (taken just before the buses are opened, for sim buses too), and the start-up's "opening the
# buses" line. The positive control runs the whole lab-2dof.yaml and the emulated paper-sim.yaml
# the same way and must see those touches (the kernel needs no CAN support: the attempt shows).
# Without strace the lock and the log line are the evidence.
#   bad_config_cli.sh TELEOPD SOURCE_DIR
set -uo pipefail
teleopd=$(realpath "$1")
src=$(realpath "$2")
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0
fail() { echo "FAIL $*"; failures=$((failures + 1)); }
have_strace=0
if command -v strace >/dev/null && strace -f -o /dev/null true 2>/dev/null; then have_strace=1; fi
[ "$have_strace" -eq 1 ] || echo "note: no usable strace here; the evidence is the instance locks and the log"

# run NAME ARGS...: teleopd ARGS under strace (if any), its locks in $work/NAME.locks; sets rc.
run() {
  local name=$1
  shift
  rm -rf "$work/$name.locks" && mkdir -p "$work/$name.locks"
  if [ "$have_strace" -eq 1 ]; then
    TELEOPD_LOCK_DIR=$work/$name.locks timeout 20 strace -f -qq -o "$work/$name.trace" \
      -e trace=socket,ioctl,openat "$teleopd" "$@" >"$work/$name.out" 2>"$work/$name.err"
  else
    TELEOPD_LOCK_DIR=$work/$name.locks timeout 20 "$teleopd" "$@" >"$work/$name.out" 2>"$work/$name.err"
    : >"$work/$name.trace"
  fi
  rc=$?
}

# touches NAME: what of a bus run NAME touched (empty: nothing).
touches() {
  local name=$1
  grep -E 'socket\((AF|PF)_CAN|ifr_name=|\.lock"' "$work/$name.trace" | head -3
  ls "$work/$name.locks" | sed 's/^/lock file /'  # a lock left behind (a run removes its own)
  grep -o 'opening the buses' "$work/$name.err" | head -1
}

# The positive controls: a good config's run touches its buses (here it then fails: no CAN).
sed -e 's|^\(  *status_socket:\).*|\1 ""|; s|^\(  *csv:\).*|\1 ""|; s|^\(  *candump:\).*|\1 ""|' \
  "$src/config/examples/lab-2dof.yaml" >"$work/lab-2dof.yaml"
run good-lab --config "$work/lab-2dof.yaml" --duration 0.2 --no-status-line
seen=$(touches good-lab)
if [ -n "$seen" ] && grep -q 'opening the buses' <<<"$seen"; then
  echo "ok   control: the whole lab-2dof.yaml touches its buses: $(head -1 <<<"$seen")"
else
  fail "control: lab-2dof.yaml touched no bus, so this test could not see one being touched: $(cat "$work/good-lab.err")"
fi
sed -e 's|^\(  *status_socket:\).*|\1 ""|' -f "$src/tests/integration/stall-tolerant.sed" \
  "$src/config/examples/paper-sim.yaml" >"$work/paper-sim.yaml"
run good-sim --config "$work/paper-sim.yaml" --duration 0.2 --no-status-line
seen=$(touches good-sim)
if [ "$rc" -eq 0 ] && grep -q 'opening the buses' <<<"$seen" &&
   { [ "$have_strace" -eq 0 ] || grep -q '\.lock"' <<<"$seen"; }; then
  echo "ok   control: paper-sim.yaml (sim) takes its lock, opens its buses and runs"
else
  fail "control: paper-sim.yaml: exit $rc, touched: '$seen': $(cat "$work/good-sim.err")"
fi

# never_touches NAME EXPECTED ARGS...: exit 1, EXPECTED in stderr, nothing touched.
never_touches() {
  local name=$1 expected=$2
  shift 2
  run "$name" "$@"
  local seen
  seen=$(touches "$name")
  if [ "$rc" -ne 1 ]; then
    fail "$name: exit $rc, expected 1: $(cat "$work/$name.err")"
  elif ! grep -qF -- "$expected" "$work/$name.err"; then
    fail "$name: expected '$expected' in: $(cat "$work/$name.err")"
  elif [ -n "$seen" ]; then
    fail "$name: a bad config touched a bus: $seen"
  else
    return 0
  fi
  return 1
}

# The issue's case: a slave axis's gear_ratio removed, on real buses.
# (The line after node 3's: a 0,/re/ range with n lost its end when the file's line parity moved.)
sed -e '/node: 3, counts_per_unit: 2607.594, velocity_counts_per_unit: 2607.594,/{n;s/gear_ratio: 50, //}' \
  "$work/lab-2dof.yaml" >"$work/no-gear.yaml"
cmp -s "$work/lab-2dof.yaml" "$work/no-gear.yaml" && fail "the gear_ratio edit did not apply"
gear="devices.slave.axes[0].gear_ratio: found nothing, required with real buses (not sim)"
never_touches no-gear-run "$gear" --config "$work/no-gear.yaml" --duration 1 --no-status-line &&
  echo "ok   lab-2dof.yaml without a gear_ratio: refused, no bus touched"
never_touches no-gear-calibrate "$gear" calibrate --config "$work/no-gear.yaml" --out "$work/cal" &&
  echo "ok   teleopd calibrate on it: refused, no bus touched"
[ ! -e "$work/cal" ] || fail "teleopd calibrate on a bad config created its output directory"

# Every file of the bad-config corpus (sim buses and real ones), as a run.
cd "$src/tests/unit/config/bad" || exit 1
checked=0
while IFS=$'\t' read -r file expected; do
  case "$file" in '' | '#'*) continue ;; esac
  checked=$((checked + 1))
  never_touches "corpus-$file" "$expected" --config "$file" --duration 1 --no-status-line
done <expected.txt
echo "$checked bad configs run (each: exit status 1, its error, no bus touched), $failures failures"
[ "$failures" -eq 0 ] && [ "$checked" -ge 30 ]
