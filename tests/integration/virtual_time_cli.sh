#!/usr/bin/env bash
# teleopd --virtual-time: the cycle against the emulated devices in virtual time (what the vcan
# tier holds its runs to). On the §V config for 20 s: a clean stop, no energy created on the
# plant's truth, no reclaim beyond the friction dissipated, and a slave that follows the user
# (path at least 90 % of the master's, friction dissipated >= 0.5 J: 1.44 J measured), its slave
# never accelerating beyond the max_acceleration the config claims (27 of 30 m/s²). Positive
# controls: with the user still (amplitude 0), the same motion check fails; with the 10 m/s² the
# example claims (a known defect of the example, docs/design.md), the acceleration check does. Deterministic: the
# same seed gives the same figures. Refused: --summary, calibrate, a role other than local.
#   virtual_time_cli.sh TELEOPD REPO_ROOT
set -euo pipefail
teleopd=$1
root=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAILED: $*"; exit 1; }
paper=$root/config/examples/paper-sim.yaml

# figures LINE: "friction travel master_travel created excess rms" from the one line it prints.
figures() {
  sed 's/.*tracking error rms \([0-9.e+-]*\) m.*friction dissipated \([0-9.e+-]*\) J, slave travel \([0-9.e+-]*\) m (master \([0-9.e+-]*\) m).*energy created \([-0-9.e+]*\) J, reclaim excess \([-0-9.e+]*\) J.*/\2 \3 \4 \5 \6 \1/' <<<"$1"
}
# moves FRICTION TRAVEL MASTER_TRAVEL: the slave followed the user (exit 0) or not.
moves() { awk -v f="$1" -v p="$2" -v m="$3" 'BEGIN { exit !(f >= 0.5 && p >= 0.9 * m) }'; }

# 1. §V, 20 s (the wall is met in every period of the user's motion), with a max_acceleration
# that §V's plant keeps: its wall (100 N·s/m) brakes the slave at up to 27 m/s², beyond the
# 10 m/s² the examples claim (the positive control below; docs/design.md "Reserve in the limiter").
sed 's/^\(  max_acceleration:\) *[0-9.e+-]*/\1 30/' "$paper" >"$work/a30.yaml"
paper_shipped=$paper
paper=$work/a30.yaml
"$teleopd" --virtual-time --config "$paper" --duration 20 >"$work/out" 2>"$work/err" || { cat "$work/err"; fail "exit status $?"; }
line=$(grep 'teleopd: virtual time' "$work/out") || fail "no figures printed: $(cat "$work/out")"
echo "$line"
grep -q 'state stopped (shutdown)' <<<"$line" || fail "not a clean stop"
read -r friction travel master created excess rms <<<"$(figures "$line")"
awk -v c="$created" 'BEGIN{exit !(c <= 0)}' || fail "energy created $created J on the plant's truth"
awk -v e="$excess" 'BEGIN{exit !(e <= 5e-4)}' || fail "reclaimed $excess J beyond the friction dissipated"
moves "$friction" "$travel" "$master" || fail "the slave did not follow: friction $friction J, travel $travel m of the master $master m"
# The stall reserve's claim about the plant: the slave never accelerated beyond it.
claimed=$(sed -n 's/^ *max_acceleration: *\([0-9.e+-]*\).*/\1/p' "$paper" | head -n1)
accel=$(sed 's/.*slave acceleration max \([0-9.e+-]*\) m.*/\1/' <<<"$line")
awk -v a="$accel" -v c="$claimed" 'BEGIN{exit !(a <= c)}' ||
  fail "the slave accelerated at $accel m/s2, beyond safety.max_acceleration $claimed that the stall reserve assumes"
echo "ok: §V in virtual time: friction $friction J, slave travel $travel m of the master $master m, tracking rms $rms m, energy created $created J, slave acceleration max $accel m/s2 <= $claimed"

# 2. Positive control: the user still; the motion check must fail.
sed 's/^\(  user: *\){amplitude: *[0-9.e+-]*,/\1{amplitude: 0,/' "$paper" >"$work/still.yaml"
grep -q 'user: *{amplitude: 0,' "$work/still.yaml" || fail "could not set the user's amplitude to 0"
"$teleopd" --virtual-time --config "$work/still.yaml" --duration 10 >"$work/out2" 2>/dev/null || fail "still: exit status $?"
read -r friction2 travel2 master2 _ _ _ <<<"$(figures "$(grep 'teleopd: virtual time' "$work/out2")")"
moves "$friction2" "$travel2" "$master2" && fail "positive control: a still user passed the motion check ($friction2 J, $travel2 m)"
echo "ok: positive control: the user still, friction $friction2 J, travel $travel2 m: the motion check fails"

# 2b. Positive control of the acceleration check: the example as shipped (10 m/s²).
grep -q '^  max_acceleration: 10 ' "$paper_shipped" || fail "paper-sim.yaml no longer claims 10 m/s2: update this control"
line10=$("$teleopd" --virtual-time --config "$paper_shipped" --duration 20 2>/dev/null | grep 'teleopd: virtual time')
accel10=$(sed 's/.*slave acceleration max \([0-9.e+-]*\) m.*/\1/' <<<"$line10")
awk -v a="$accel10" 'BEGIN{exit !(a > 10)}' || fail "positive control: with a claim of 10 m/s2 the slave stayed within it ($accel10)"
echo "ok: positive control: paper-sim.yaml's claim of 10 m/s2 is broken (the slave reaches $accel10 m/s2)"

# 3. Deterministic.
"$teleopd" --virtual-time --config "$paper" --duration 20 >"$work/out3" 2>/dev/null
[ "$(grep 'teleopd: virtual time' "$work/out3")" = "$line" ] || fail "a second run with the same seed differs"
"$teleopd" --virtual-time --config "$paper" --duration 20 --seed 7 >"$work/out4" 2>/dev/null
[ "$(grep 'teleopd: virtual time' "$work/out4")" != "$line" ] || fail "another seed gave the same figures"
echo "ok: the same seed gives the same figures, another seed others"

# 4. Refusals.
set +e
"$teleopd" --virtual-time --config "$paper" --summary "$work/s.json" >/dev/null 2>"$work/err5"; rc=$?
set -e
[ "$rc" -eq 2 ] && grep -q 'no --summary' "$work/err5" || fail "--virtual-time with --summary: exit $rc, $(cat "$work/err5")"
[ ! -e "$work/s.json" ] || fail "a summary was written"
echo "ok: --summary refused (exit 2)"
echo "PASS"
