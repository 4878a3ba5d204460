#!/usr/bin/env bash
# Writes that matter: teleopd refuses at start an output it cannot create (before any bus is
# touched), a trace or candump log whose writes fail makes the exit status 1, and a summary that
# could not be written at the end makes it non-zero and leaves no truncated file. The full-disk case needs a tiny tmpfs (root); without
# root it is reported and skipped (exit 77), the other checks still run.
#   outputs_cli.sh TELEOPD REPO_ROOT
set -euo pipefail
teleopd=$1
root=$2
work=$(mktemp -d)
mounted=""
cleanup() { [ -n "$mounted" ] && umount "$mounted" 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
sed -e 's|^\(  *status_socket:\).*|\1 ""|' "$root/config/examples/paper-sim.yaml" > "$work/config.yaml"
fail() { echo "FAILED: $*"; exit 1; }

# 1. A summary in a directory that does not exist: refused at start, naming the path.
set +e
"$teleopd" --config "$work/config.yaml" --duration 5 --summary "$work/missing/dir/s.json" --no-status-line \
  >"$work/out1" 2>"$work/err1"
rc=$?
set -e
[ "$rc" -ne 0 ] || fail "a summary path in a missing directory was accepted"
grep -q "summary $work/missing/dir/s.json: cannot create it" "$work/err1" || { cat "$work/err1"; fail "no clear refusal"; }
grep -q "running" "$work/err1" && fail "the run started although its summary cannot be written"
echo "ok: unwritable summary path refused at start: $(grep -o 'summary .*' "$work/err1" | head -1)"

# 1b. A summary named as the flight recorder's file beside it: refused at start.
set +e
"$teleopd" --config "$work/config.yaml" --duration 5 --summary "$work/last-stop.csv" --no-status-line \
  >"$work/out1b" 2>"$work/err1b"
rc=$?
set -e
[ "$rc" -ne 0 ] || fail "a summary named last-stop.csv was accepted"
grep -q "last-stop.csv beside the summary is the flight recorder's" "$work/err1b" || { cat "$work/err1b"; fail "no clear refusal"; }
echo "ok: a summary named as the flight recorder's file refused at start"

# 2. The same for the trace (telemetry.csv).
sed -e "s|^\(  *csv:\).*|\1 \"$work/missing/trace.csv\"|" "$work/config.yaml" > "$work/config-csv.yaml"
set +e
"$teleopd" --config "$work/config-csv.yaml" --duration 5 --no-status-line >"$work/out2" 2>"$work/err2"
rc=$?
set -e
[ "$rc" -ne 0 ] || fail "an unwritable telemetry.csv was accepted"
grep -q "telemetry.csv $work/missing/trace.csv: cannot create it" "$work/err2" || { cat "$work/err2"; fail "no clear refusal for the trace"; }
echo "ok: unwritable trace path refused at start"

# 3. A trace or candump log whose writes fail (/dev/full opens, and every write to it fails with
# ENOSPC; no root needed): the run says so and its exit status is 1. The control: the same run
# with both in files exits 0 and writes them, so the status does follow the writes.
sed -e "s|^\(  *csv:\).*|\1 \"$work/trace.csv\"|; s|^\(  *candump:\).*|\1 \"$work/can.log\"|" \
  "$work/config.yaml" > "$work/config-files.yaml"
set +e
"$teleopd" --config "$work/config-files.yaml" --duration 0.5 --no-status-line >"$work/out-files" 2>"$work/err-files"
rc=$?
set -e
[ "$rc" -eq 0 ] && [ -s "$work/trace.csv" ] && [ -s "$work/can.log" ] ||
  { cat "$work/err-files"; fail "control: a run with its trace and log in files: exit $rc"; }
echo "ok: control: trace and candump log written, exit status 0"
for output in csv candump; do
  sed -e "s|^\(  *$output:\).*|\1 /dev/full|" "$work/config-files.yaml" > "$work/config-full-$output.yaml"
  grep -q "^  *$output: /dev/full" "$work/config-full-$output.yaml" || fail "telemetry.$output was not set"
  set +e
  "$teleopd" --config "$work/config-full-$output.yaml" --duration 0.5 --no-status-line \
    >"$work/out-full-$output" 2>"$work/err-full-$output"
  rc=$?
  set -e
  [ "$rc" -eq 1 ] || { cat "$work/err-full-$output"; fail "telemetry.$output on /dev/full: exit status $rc, expected 1"; }
  what=$([ "$output" = csv ] && echo "trace /dev/full: write failed" || echo "candump log /dev/full: write failed")
  grep -q "$what" "$work/err-full-$output" || { cat "$work/err-full-$output"; fail "telemetry.$output: no '$what' logged"; }
  echo "ok: telemetry.$output on a full device: exit status 1, logged: $(grep -o "$what.*" "$work/err-full-$output" | head -1)"
done

# 4. A full disk at the end: the summary cannot be written, the exit status says so, no file.
if [ "$(id -u)" -ne 0 ] || ! mkdir -p "$work/tiny" || ! mount -t tmpfs -o size=16k tmpfs "$work/tiny" 2>/dev/null; then
  echo "skipped: the full-disk check needs root to mount a 16 kB tmpfs"
  exit 77
fi
mounted=$work/tiny
dd if=/dev/zero of="$work/tiny/filler" bs=1k count=16 2>/dev/null || true  # fills it
set +e
"$teleopd" --config "$work/config.yaml" --duration 0.5 --summary "$work/tiny/s.json" --no-status-line \
  >"$work/out3" 2>"$work/err3"
rc=$?
set -e
[ "$rc" -ne 0 ] || { cat "$work/err3"; fail "exit status 0 although the summary could not be written"; }
[ ! -e "$work/tiny/s.json" ] || fail "a summary file was left on the full disk ($(stat -c %s "$work/tiny/s.json") bytes)"
grep -q "no summary written\|cannot create" "$work/err3" || { cat "$work/err3"; fail "the failure was not logged"; }
[ ! -e "$work/tiny/last-stop.csv" ] && [ ! -e "$work/tiny/last-stop.csv.tmp" ] ||
  fail "a last-stop.csv was left on the full disk"
grep -q "flight recorder $work/tiny/last-stop.csv: " "$work/err3" || { cat "$work/err3"; fail "the recorder's failure was not logged"; }
echo "ok: full disk: exit status $rc, no summary file, logged: $(grep -o 'summary .*' "$work/err3" | head -1)"
