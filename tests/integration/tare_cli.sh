#!/usr/bin/env bash
# teleopctl tare on a running teleopd (paper-sim.yaml in real time, its emulated sensor reading
# 0.3 N too much: sim.force_sensor.offset), through the control socket:
#  - §V's hand moves from the start: the start's tare is refused and logged as a warning naming
#    the motion; `teleopctl tare` exits 1 and says the slave moved;
#  - the control: the hand at rest, `teleopctl tare` exits 0 and removes 0.3 N, and
#    `teleopctl status` shows it (so the refusal above is not a tare that cannot succeed).
#   tare_cli.sh TELEOPD TELEOPCTL SOURCE_DIR
set -uo pipefail
. "$(dirname "$0")/running_daemon_lib.sh"

# config NAME [SED...]: paper-sim.yaml with the socket, the sensor's offset and tares on. The
# drives' monitors outlast this shared host's stalls (stall-tolerant.sed); the limiter's reserve
# for a 100 ms stall would then hold the slave still from a 10 mJ tank, so the tank starts at 1 J.
config() {
  local name=$1
  shift
  sed -e "s|^\(  *status_socket:\).*|\1 \"$sock\"|" -f "$src/tests/integration/stall-tolerant.sed" \
    -e 's|^\(  bus: {adapter_tx_us: 20.*\)$|\1\n  force_sensor: {offset: 0.3}|' \
    -e 's|^\(    scale: 0.001 .*\)$|\1\n    max_tare: 0.5|' -e 's|^\(    initial_energy:\) 0.01 |\1 1.0 |' "$@" \
    "$src/config/examples/paper-sim.yaml" >"$work/$name.yaml"
  grep -q '^    max_tare: 0.5' "$work/$name.yaml" && grep -q 'force_sensor: {offset: 0.3}' "$work/$name.yaml" &&
    grep -q '^    initial_energy: 1.0 ' "$work/$name.yaml" ||
    { echo "FAIL paper-sim.yaml moved: the edits did not apply"; exit 1; }
}
# start NAME: teleopd on that config, until running (15 s at most).
start() {
  TELEOPD_LOCK_DIR=$work "$teleopd" --config "$work/$1.yaml" --duration 60 --no-status-line \
    >"$work/$1.out" 2>"$work/$1.log" &
  pid=$!
  for _ in $(seq 150); do
    ctl --json status 2>/dev/null | grep -q '"state":"running"' && return 0
    sleep 0.1
  done
  cat "$work/$1.log"
  echo "FAIL teleopd did not reach running"
  exit 1
}
finish() {
  kill -TERM "$pid"
  wait "$pid"
  pid=""
}

# 1. The hand moves (0.25 m/s at the start).
config moving
start moving
sleep 0.5
if grep -qF "<4>teleopd: force sensor tare refused: the slave moved (joint 0" "$work/moving.log"; then
  echo "ok   the start's tare in motion: refused and logged ($(grep -F 'tare refused' "$work/moving.log" | head -1))"
else
  fail "the start's tare was not refused as motion: $(grep -F tare "$work/moving.log")"
fi
out=$(ctl tare 2>&1)
status=$?
if [ "$status" -eq 1 ] && grep -qF "the slave moved" <<<"$out"; then
  echo "ok   teleopctl tare in motion: exit 1: $out"
else
  fail "teleopctl tare in motion: exit $status, said: $out"
fi
finish

# 2. The control: the hand at rest.
config resting -e 's|user: {amplitude: 0.25, omega: 1.0}|user: {amplitude: 0, omega: 1.0}|'
grep -q 'user: {amplitude: 0,' "$work/resting.yaml" || fail "the user edit did not apply"
start resting
sleep 0.5
out=$(ctl tare 2>&1)
status=$?
if [ "$status" -eq 0 ] && grep -qE "tare applied: offset \[0\.(3|29|30|31)" <<<"$out"; then
  echo "ok   control: teleopctl tare at rest: exit 0: $out"
else
  fail "teleopctl tare at rest: exit $status, said: $out"
fi
ctl status | grep -qF "force tare:" || fail "teleopctl status does not show the tare: $(ctl status 2>&1)"
finish
[ "$failures" -eq 0 ] || { echo "--- logs"; cat "$work/moving.log" "$work/resting.log"; }
[ "$failures" -eq 0 ]
