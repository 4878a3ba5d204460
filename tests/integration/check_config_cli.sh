#!/usr/bin/env bash
# `teleopd --check-config` as a user runs it: every example config is valid (exit 0, prints the
# derived figures), every file of the bad-config corpus exits 1 with exactly its expected error.
#   check_config_cli.sh TELEOPD SOURCE_DIR
set -uo pipefail
teleopd=$1
src=$2
failures=0
for example in "$src"/config/examples/*.yaml; do
  if out=$("$teleopd" --check-config "$example" 2>&1) && grep -q "load:" <<<"$out"; then
    echo "ok   $(basename "$example"): valid"
  else
    echo "FAIL $(basename "$example"): $out"
    failures=$((failures + 1))
  fi
done
cd "$src/tests/unit/config/bad" || exit 1
checked=0
while IFS=$'\t' read -r file expected; do
  case "$file" in ''|'#'*) continue ;; esac
  out=$("$teleopd" --check-config "$file" 2>&1)
  status=$?
  checked=$((checked + 1))
  if [ "$status" -ne 1 ] || [ "$out" != "$expected" ]; then
    echo "FAIL $file: exit $status, said: $out"
    echo "     expected: $expected"
    failures=$((failures + 1))
  fi
done < expected.txt
echo "$checked bad configs checked, $failures failures"

# role: master with the master's devices only is a valid config: --check-config names the role,
# its topics and says the devices are the master's only (the run itself: two_pc_cli.sh).
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The master's side of paper-sim.yaml: its devices only (the slave's and the force sensor are the
# slave teleopd's; a role: master config that lists them is refused, bad/role_*.yaml).
{ awk '/^devices:/ { devices = 1 } devices && /^  slave:/ { skip = 1 } /^canopen:/ { skip = devices = 0 } !skip' "$src/config/examples/paper-sim.yaml"
  printf '\nrole: master\nnetwork:\n  timeout_ms: 100\n'; } >"$work/master.yaml"
if out=$("$teleopd" --check-config "$work/master.yaml" 2>&1) && grep -q "network: role master" <<<"$out" &&
   grep -q "devices: the master's only" <<<"$out" && ! grep -q "does not run" <<<"$out"; then
  echo "ok   role: master: valid, the master's devices only"
else
  echo "FAIL role: master --check-config: $out"; failures=$((failures + 1))
fi
# teleopd calibrate with role master calibrates the master's axes; the default --axes slave is
# refused before anything is touched, saying what to give instead.
out=$(TELEOPD_LOCK_DIR=$work timeout 20 "$teleopd" calibrate --config "$work/master.yaml" --out "$work/cal" 2>&1)
status=$?
if [ "$status" -ne 0 ] && grep -q "calibrate --axes slave: this teleopd (role master) drives no slave axes; calibrate them on the other PC, or give --axes master" <<<"$out"; then
  echo "ok   role: master: calibrate --axes slave refused"
else
  echo "FAIL role: master calibrate --axes slave: exit $status, said: $out"; failures=$((failures + 1))
fi
[ "$failures" -eq 0 ] && [ "$checked" -ge 30 ]
