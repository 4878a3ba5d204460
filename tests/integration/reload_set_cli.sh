#!/usr/bin/env bash
# README, end to end on a running teleopd (paper-sim.yaml, in real time):
#  - "an invalid reload is refused and the running values stay": SIGHUP with a file whose friction
#    is changed and one value out of range, then with a file cut short after that change: each is
#    logged as refused, the daemon runs on, and the friction in effect is still the old one (the
#    next `teleopctl set` logs it as its old value: 0.1, not the refused files' 0.3);
#  - teleopctl set: an accepted change exits 0 and is logged as `key: old → new` at notice level
#    (<5>), a raised friction at warning level (<4>); a refused one exits 1 with the rule's range,
#    changes nothing and logs no change;
#  - the control: a valid SIGHUP is taken, logged as `SIGHUP: key: old → new`, so the read-back
#    above would have seen a refused file's values had they been taken.
#   reload_set_cli.sh TELEOPD TELEOPCTL SOURCE_DIR
set -uo pipefail
. "$(dirname "$0")/running_daemon_lib.sh"
# The drives' monitors outlast this shared host's stalls: the subject here is the reload.
sed -e "s|^\(  *status_socket:\).*|\1 \"$sock\"|" -f "$src/tests/integration/stall-tolerant.sed" \
  "$src/config/examples/paper-sim.yaml" >"$work/good.yaml"
grep -q '^    coulomb: 0.1 ' "$work/good.yaml" || { echo "FAIL paper-sim.yaml's friction moved"; exit 1; }
cp "$work/good.yaml" "$work/teleopd.yaml"
log() { cat "$work/teleopd.log"; }
# wait_log PATTERN COUNT: until the log has COUNT lines matching PATTERN (10 s at most).
wait_log() {
  for _ in $(seq 100); do
    [ "$(grep -cF -- "$1" "$work/teleopd.log")" -ge "$2" ] && return 0
    sleep 0.1
  done
  return 1
}

TELEOPD_LOCK_DIR=$work "$teleopd" --config "$work/teleopd.yaml" --duration 60 --no-status-line \
  >"$work/teleopd.out" 2>"$work/teleopd.log" &
pid=$!
for _ in $(seq 150); do
  ctl --json status 2>/dev/null | grep -q '"state":"running"' && break
  sleep 0.1
done
ctl --json status | grep -q '"state":"running"' || { log; echo "FAIL teleopd did not reach running"; exit 1; }
echo "ok   running: $(ctl --json status | grep -o '"state":"[a-z_]*"')"

# 1. An invalid reload: the friction changed to 0.3, and a viscous friction out of range.
sed -e 's|^\(    coulomb:\) 0.1 |\1 0.3 |; s|^\(    viscous:\) 2.0 |\1 -2.0 |' "$work/good.yaml" >"$work/teleopd.yaml"
kill -HUP "$pid"
if wait_log "SIGHUP: reload refused, the running parameters stay: " 1 &&
   grep -qF "passivity.friction.viscous: found '-2.0', expected [0, 100000] N·s/m or N·m·s/rad" "$work/teleopd.log"; then
  echo "ok   SIGHUP with viscous -2.0: refused, naming the key and its range"
else
  fail "the invalid reload was not refused as expected: $(log | tail -5)"
fi
# 2. The same change in a file cut short (the rest of it lost): refused, nothing of it taken.
head -c "$(grep -b -m1 '^realtime:' "$work/good.yaml" | cut -d: -f1)" "$work/good.yaml" |
  sed -e 's|^\(    coulomb:\) 0.1 |\1 0.3 |' >"$work/teleopd.yaml"
grep -q '^    coulomb: 0.3 ' "$work/teleopd.yaml" && ! grep -q '^safety:' "$work/teleopd.yaml" || fail "the cut file is not cut"
kill -HUP "$pid"
if wait_log "SIGHUP: reload refused, the running parameters stay: " 2; then
  echo "ok   SIGHUP with a file cut short: refused ($(grep -F 'reload refused' "$work/teleopd.log" | tail -1 | sed 's/.*stay: //'))"
else
  fail "the cut reload was not refused: $(log | tail -5)"
fi
grep -F "SIGHUP: passivity.friction" "$work/teleopd.log" && fail "a refused reload logged a change"
kill -0 "$pid" 2>/dev/null || fail "teleopd stopped after a refused reload"
# Still answering (a stall of this shared host may safe-stop the cycle meanwhile: not the subject).
ctl --json status | grep -q '"ok":true' || fail "no status after the refused reloads: $(ctl status 2>&1)"

# 3. teleopctl set, accepted: its old value is the value in effect (0.1: the refused 0.3 never was).
# A lowered friction is a notice.
set_ok() {  # set_ok KEY VALUE: retried while the previous change is still pending
  for _ in $(seq 20); do
    out=$(ctl set "$1" "$2" 2>&1) && return 0
    grep -q 'pending' <<<"$out" || return 1
    sleep 0.1
  done
  return 1
}
if set_ok passivity.friction.coulomb 0.05; then
  echo "ok   teleopctl set passivity.friction.coulomb 0.05: exit 0 ($out)"
else
  fail "teleopctl set passivity.friction.coulomb 0.05 was refused: $out"
fi
if wait_log "<5>teleopd: teleopctl set: passivity.friction.coulomb: 0.1 → 0.05" 1; then
  echo "ok   logged at notice level: teleopctl set: passivity.friction.coulomb: 0.1 → 0.05 (0.1: the refused reloads left it)"
else
  fail "no notice 'teleopctl set: passivity.friction.coulomb: 0.1 → 0.05': $(grep -F 'teleopctl set' "$work/teleopd.log")"
fi
# A raised friction is a warning.
set_ok passivity.friction.coulomb 0.08 || fail "teleopctl set passivity.friction.coulomb 0.08 was refused: $out"
if wait_log "<4>teleopd: teleopctl set: passivity.friction.coulomb: 0.05 → 0.08 (friction raised while running" 1; then
  echo "ok   a raised friction: logged at warning level"
else
  fail "no warning for the raised friction: $(grep -F 'teleopctl set' "$work/teleopd.log")"
fi
# 4. teleopctl set, refused: exit 1, the range, no change logged.
out=$(ctl set passivity.friction.coulomb 1e9 2>&1)
status=$?
if [ "$status" -eq 1 ] &&
   grep -qF "set passivity.friction.coulomb: found '1e9', expected [0, 10000] N or N·m" <<<"$out"; then
  echo "ok   teleopctl set passivity.friction.coulomb 1e9: exit 1: $out"
else
  fail "teleopctl set ... 1e9: exit $status, said: $out"
fi
out=$(ctl set passivity.friction.nosuchkey 1 2>&1)
status=$?
[ "$status" -eq 1 ] || fail "teleopctl set of an unknown key: exit $status, said: $out"
sleep 0.3
grep -F "teleopctl set: passivity.friction.coulomb: 0.08 →" "$work/teleopd.log" && fail "a refused set logged a change"

# 5. The control: a valid reload is taken and logged, from the value in effect (0.08, the last set).
sed -e 's|^\(    coulomb:\) 0.1 |\1 0.06 |; s|^\(  slave_stiffness:\) 100 |\1 120 |' "$work/good.yaml" >"$work/teleopd.yaml"
kill -HUP "$pid"
if wait_log "SIGHUP: tunables reloaded" 1 &&
   grep -qF "<5>teleopd: SIGHUP: passivity.friction.coulomb: 0.08 → 0.06" "$work/teleopd.log" &&
   grep -qF "<5>teleopd: SIGHUP: transparency.slave_stiffness: 100 → 120" "$work/teleopd.log"; then
  echo "ok   control: a valid SIGHUP is taken and logged (coulomb 0.08 → 0.06, stiffness 100 → 120)"
else
  fail "the valid reload was not logged as expected: $(grep -F SIGHUP "$work/teleopd.log")"
fi

kill -TERM "$pid"
wait "$pid"
status=$?
pid=""
[ "$status" -eq 0 ] || fail "teleopd exited $status after SIGTERM: $(log | tail -5)"
[ "$failures" -eq 0 ] || { echo "--- teleopd's log"; log; }
[ "$failures" -eq 0 ]
