#!/usr/bin/env bash
# One teleopd per set of buses, as an operator sees it: a teleopd runs the embedded sim config; a
# second one on the same config (another spelling of its path) is refused with
#   teleopd: sim (CONFIG) is already driven by teleopd pid N (lock FILE)
# and a non-zero exit, before it touches any bus; the first runs on. Then the first is killed with
# SIGKILL (its lock file stays, with its pid): a third starts and reaches operation.
#   instance_lock_cli.sh TELEOPD REPO_ROOT
set -euo pipefail
teleopd=$(realpath "$1")
root=$2
work=$(realpath "$(mktemp -d)")
export TELEOPD_LOCK_DIR=$work/locks
first=""
cleanup() { [ -n "$first" ] && kill -9 "$first" 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
fail() { echo "FAILED: $*"; for f in "$work"/err*; do echo "--- $f"; cat "$f"; done; exit 1; }
# The locks are the subject: drives' monitors that outlast host stalls (stall-tolerant.sed).
sed -e 's|^\(  *status_socket:\).*|\1 ""|' -f "$root/tests/integration/stall-tolerant.sed" \
  "$root/config/examples/paper-sim.yaml" > "$work/config.yaml"
for key in "drive_deadline_ms: 100" "sync_timeout_ms: 250" "max_missed_cycles: 50"; do
  grep -q "^ *$key" "$work/config.yaml" || { echo "FAILED: '$key' not set in config.yaml"; exit 1; }
done

# Waits up to 20 s for "all drives in operation enabled" in FILE while PID lives.
wait_running() {
  for _ in $(seq 200); do
    grep -q "all drives in operation enabled" "$2" && return 0
    kill -0 "$1" 2>/dev/null || return 1
    sleep 0.1
  done
  return 1
}

# 1. The first instance, in operation.
"$teleopd" --config "$work/config.yaml" --duration 60 --no-status-line >"$work/out1" 2>"$work/err1" &
first=$!
wait_running "$first" "$work/err1" || fail "the first teleopd did not reach operation"
echo "ok: first teleopd (pid $first) in operation"

# 2. A second one on the same file, named another way: refused.
set +e
(cd "$work" && "$teleopd" --config ./config.yaml --duration 5 --no-status-line >"$work/out2" 2>"$work/err2")
rc=$?
set -e
[ "$rc" -ne 0 ] || fail "the second teleopd was not refused (exit status 0)"
pattern="^<3>teleopd: sim \\($work/config.yaml\\) is already driven by teleopd pid $first \\(lock $TELEOPD_LOCK_DIR/sim:[0-9a-f]{16}\\.lock\\)\$"
grep -Eq "$pattern" "$work/err2" || fail "no refusal of the expected shape (expected /$pattern/)"
# Refused before any bus: no bus opened, no emulated device, no start-up.
! grep -q "emulated devices\|state starting\|instance lock /" "$work/err2" || fail "the second teleopd went past its lock"
kill -0 "$first" 2>/dev/null || fail "the first teleopd ended when the second was refused"
echo "ok: second refused, exit status $rc: $(grep -o 'teleopd: sim .*' "$work/err2")"

# 3. SIGKILL the first: no clean-up, its lock file stays with its pid.
lock=$(grep -Eo "$TELEOPD_LOCK_DIR/sim:[0-9a-f]{16}\\.lock" "$work/err2" | head -1)
kill -9 "$first"
wait "$first" 2>/dev/null || true
killed=$first
first=""
[ -e "$lock" ] || fail "the killed teleopd's lock file $lock is gone (nothing stale tested)"
[ "$(head -1 "$lock")" = "$killed" ] || fail "the stale lock file holds '$(head -1 "$lock")', not pid $killed"
echo "ok: first killed with SIGKILL, stale lock $lock left with pid $killed"

# 4. A third starts despite the stale file, reaches operation, stops cleanly.
set +e
"$teleopd" --config "$work/config.yaml" --duration 2 --no-status-line >"$work/out3" 2>"$work/err3"
rc=$?
set -e
[ "$rc" -eq 0 ] || fail "the third teleopd failed (exit status $rc) after a stale lock"
grep -q "all drives in operation enabled" "$work/err3" || fail "the third teleopd never reached operation"
[ ! -e "$lock" ] || fail "the third teleopd left its lock file behind after a clean stop"
echo "ok: third teleopd ran to a clean stop despite the stale lock (exit status 0, lock file removed)"
