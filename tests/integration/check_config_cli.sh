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
[ "$failures" -eq 0 ] && [ "$checked" -ge 30 ]
