#!/usr/bin/env bash
# Smoke test for vcan-sim/tools/plot_figures.py: run teleop-sim fig4, sec5 and mismatch
# (none + windowed, 5 s each), plot them, check the three PNGs; and teleopd's last-stop.csv of a
# run that a safety limit stops (--stop).
#
# usage: test_plot_figures.sh TELEOP_SIM PLOT_FIGURES_PY TELEOPD PAPER_SIM_YAML
# The Python interpreter is $PLOT_PYTHON if set (CMake sets it to the one it
# found with matplotlib), else the first of python3, /usr/bin/python3 that can
# import matplotlib.
set -u

die() { echo "test_plot_figures: FAIL: $*" >&2; exit 1; }

[ $# -eq 4 ] || die "usage: $0 TELEOP_SIM PLOT_FIGURES_PY TELEOPD PAPER_SIM_YAML"
sim=$1
script=$2
teleopd=$3
paper_sim=$4
[ -x "$sim" ] || die "teleop-sim not found or not executable: $sim"
[ -f "$script" ] || die "plot script not found: $script"

python=${PLOT_PYTHON:-}
if [ -z "$python" ]; then
  for cand in python3 /usr/bin/python3; do
    if command -v "$cand" >/dev/null 2>&1 && "$cand" -c 'import matplotlib' >/dev/null 2>&1; then
      python=$cand
      break
    fi
  done
fi
[ -n "$python" ] || die "no python3 with matplotlib found (install python3-matplotlib)"

work=$(mktemp -d "${TMPDIR:-/tmp}/test_plot_figures.XXXXXX") || die "mktemp failed"
trap 'rm -rf "$work"' EXIT

run() {
  local log=$1; shift
  "$@" >"$work/$log.log" 2>&1 || { cat "$work/$log.log" >&2; die "command failed: $*"; }
}

run fig4     "$sim" fig4 --duration 5 --out "$work/fig4"
run none     "$sim" sec5 --estimator none --duration 5 --out "$work/none"
run windowed "$sim" sec5 --estimator windowed --duration 5 --out "$work/windowed"
run mismatch "$sim" mismatch --seeds 1 --duration 2 --out "$work/mismatch"
run plot     "$python" "$script" --fig4 "$work/fig4" --sec5 "$work/none" "$work/windowed" \
                                 --mismatch "$work/mismatch" --out "$work/png"
# teleopd calibrate's figure, from a Table I calibration's calibration.json (a fixture written by
# test_calibration_accuracy with TELEOP_CALIBRATION_OUT).
run calibration "$python" "$script" --calibration "$(dirname "$0")/calibration_table1.json" --out "$work/png"

# teleopd's flight recorder: §V with a tight position-error limit stops by itself within a second
# (real time), writing last-stop.csv beside the summary. The start's transient peaks at about 0.10 m
# (virtual time: 0.102 m with the mapping written, 0.107 m before, when 0.1 was the limit and the
# stop came by 7 mm): at 0.05 m it stops within 0.3 s whatever the start's length.
sed 's/^  max_position_error: .*/  max_position_error: 0.05/' "$paper_sim" >"$work/stop.yaml"
grep -q '^  max_position_error: 0.05$' "$work/stop.yaml" || die "paper-sim.yaml has no safety.max_position_error to set"
mkdir -p "$work/run"
"$teleopd" --config "$work/stop.yaml" --duration 3 --summary "$work/run/summary.json" --no-status-line \
  >"$work/teleopd.log" 2>&1  # exit status 1: the run ended in a safe stop
[ -f "$work/run/last-stop.csv" ] || { cat "$work/teleopd.log" >&2; die "teleopd wrote no last-stop.csv"; }
head -1 "$work/run/last-stop.csv" | grep -q '"cause": "master-slave position error above its limit"' ||
  die "last-stop.csv: not the position error's stop: $(head -1 "$work/run/last-stop.csv")"
run stop "$python" "$script" --stop "$work/run/last-stop.csv" --out "$work/png"

min_bytes=10240
png_magic='89504e470d0a1a0a'
for name in fig4.png fig5_fig6.png energy.png mismatch.png calibration.png last-stop.png; do
  f=$work/png/$name
  [ -f "$f" ] || die "$name was not written"
  magic=$(head -c 8 "$f" | od -An -tx1 | tr -d ' \n')
  [ "$magic" = "$png_magic" ] || die "$name is not a PNG (first bytes: $magic)"
  size=$(wc -c <"$f")
  [ "$size" -gt "$min_bytes" ] || die "$name is only $size bytes (expected > $min_bytes)"
  echo "ok: $name ($size bytes)"
done

# A missing input must fail with a message naming it.
if "$python" "$script" --fig4 "$work/does-not-exist" --out "$work/png2" >"$work/neg.log" 2>&1; then
  die "plot script succeeded on a missing input directory"
fi
grep -q 'does-not-exist/trace.csv' "$work/neg.log" || die "missing-input error does not name the file: $(cat "$work/neg.log")"
echo "ok: missing input rejected"

# A last-stop.csv cut short (its stop's row lost) must fail, saying so.
head -n -1 "$work/run/last-stop.csv" >"$work/cut.csv"
if "$python" "$script" --stop "$work/cut.csv" --out "$work/png3" >"$work/cut.log" 2>&1; then
  die "plot script drew a last-stop.csv without its stop's row"
fi
grep -q "is not the stop's" "$work/cut.log" || die "cut last-stop.csv: $(cat "$work/cut.log")"
echo "ok: a last-stop.csv without its stop's row rejected"
echo "test_plot_figures: PASS"
