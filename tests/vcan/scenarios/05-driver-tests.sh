#!/bin/sh
# VCAN-RESULTS: driver-tests   (declared: run-all fails a name without a result line)
# Scenario 5: the driver tests that need a real kernel CAN interface (test_drivers, the
# SocketCanVcan and LinkControlVcan suites, on ${IFACE0}), and the LinkControl suite, whose
# "lo is not CAN" check needs a kernel that knows the link type. One result per test
# (drivers/<Suite.Test>) and one for the scenario (driver-tests).
. "$(dirname "$0")/common.sh"
name=driver-tests
bin=$(need_bin test_drivers) || { result $name SKIP "test_drivers not built"; exit 0; }
dir=$(scenario_dir $name)
filter=${VCAN_GTEST_FILTER:-SocketCanVcan*:*Vcan*:LinkControl.*}
echo "running: TELEOP_VCAN_IFACE=$IFACE0 $bin --gtest_filter='$filter'"
TELEOP_VCAN_IFACE=$IFACE0 "$bin" --gtest_filter="$filter" --gtest_color=no >"$dir/gtest.log" 2>&1
rc=$?
# Per test: [ RUN ] ... then [ OK ] / [ FAILED ] / [ SKIPPED ]; the reason of a failure is the
# first "file:line: Failure" and the line after it, of a skip the "Skipped" message.
awk '
  /^\[ RUN      \]/ { test = $4; reason = ""; grab = 0; next }
  test != "" && /: Failure$/ && reason == "" { n = split($1, p, "/"); reason = p[n]; grab = 2; next }
  test != "" && /: Skipped$/ && reason == "" { grab = 1; next }
  grab > 0 { line = $0; gsub(/^[ \t]+/, "", line); reason = reason (reason == "" ? "" : " ") line; grab--; next }
  /^\[       OK \]/ { print "VCAN-RESULT drivers/" test " PASS " $(NF-1) " " $NF; test = ""; next }
  /^\[  FAILED  \]/ && test != "" { print "VCAN-RESULT drivers/" test " FAIL " reason; test = ""; next }
  /^\[  SKIPPED \]/ && test != "" { print "VCAN-RESULT drivers/" test " SKIP " reason; test = ""; next }
' "$dir/gtest.log"
passed=$(grep -c '^\[       OK \]' "$dir/gtest.log")
failed=$(grep -c '^\[  FAILED  \] [A-Za-z]*\.[A-Za-z]* ' "$dir/gtest.log")
skipped=$(grep -c '^\[  SKIPPED \] [A-Za-z]*\.' "$dir/gtest.log")
if [ "$rc" -ne 0 ] || [ "$failed" -gt 0 ]; then
  show "$dir/gtest.log" "test_drivers output"
  result $name FAIL "test_drivers exit $rc: $passed passed, $failed failed, $skipped skipped"
elif [ "$skipped" -gt 0 ]; then
  # On a kernel with vcan every one of these can run: a skip means the test never met the bus.
  show "$dir/gtest.log" "test_drivers output"
  result $name FAIL "$skipped of the vcan tests skipped on a kernel that has vcan ($passed passed)"
elif [ "$passed" -eq 0 ]; then
  show "$dir/gtest.log" "test_drivers output"
  result $name FAIL "no test passed ($skipped skipped): the filter '$filter' matched nothing usable"
else
  [ "${VCAN_VERBOSE:-}" = 1 ] && show "$dir/gtest.log" "test_drivers output"
  result $name PASS "$passed passed, $skipped skipped"
fi
