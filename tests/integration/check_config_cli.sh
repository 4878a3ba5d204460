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

# role: master is a valid config that teleopd does not run yet: --check-config says so, a run is
# refused (exit 1, the reason named) before any bus is opened.
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
{ cat "$src/config/examples/paper-sim.yaml"
  printf '\nrole: master\nnetwork:\n  timeout_ms: 100\n'; } >"$work/master.yaml"
if out=$("$teleopd" --check-config "$work/master.yaml" 2>&1) && grep -q "does not run this role yet" <<<"$out"; then
  echo "ok   role: master: valid, and said not to run yet"
else
  echo "FAIL role: master --check-config: $out"; failures=$((failures + 1))
fi
out=$(TELEOPD_LOCK_DIR=$work timeout 20 "$teleopd" --config "$work/master.yaml" --duration 1 2>&1)
status=$?
if [ "$status" -eq 1 ] && grep -q "role: master: teleopd does not run the master-slave mode" <<<"$out" &&
   ! grep -q "operation enabled" <<<"$out"; then
  echo "ok   role: master: the run is refused before anything moves"
else
  echo "FAIL role: master run: exit $status, said: $out"; failures=$((failures + 1))
fi
[ "$failures" -eq 0 ] && [ "$checked" -ge 30 ]
