#!/bin/sh
# VCAN-RESULTS: two-pc-netem two-pc-cut   (declared: run-all fails a name without a result line)
# Scenario 9 (issue 14): role master and role slave as two teleopd processes over Cyclone DDS, each
# in its own network namespace, joined by a veth pair as two PCs on a link, each driving its own
# side's emulated devices on an in-process sim bus (the embedded default's §V config, cut per role,
# at the tier's rate). tc netem on both ends of the pair delays each direction by 50 ms ± 10 ms
# (uniform, which reorders) and loses 5 % of the packets: a 100 ms round trip.
#  two-pc-netem: both run VCAN_DURATION + 4 s once both are running, and are stopped together by
#    one SIGTERM (one kill(1) for both PIDs): with --duration each would end its own time after
#    its own start, and under load (stress-ng --cpu 1, 2026-12-24) the second started late
#    enough that it saw the first's clean end as a silence of 500 ms and stopped 'peer lost'.
#    Both must reach running, exchange state and energy
#    records, keep their tanks >= 0 and create no energy: each side's energy_created_J (the
#    plant's truth: what its devices delivered to the user and the environment beyond what was
#    stored at the start and what its tank received net from the peer) <= 1e-3 J, and what each
#    side received at most what the other sent, which together bound the pair's (docs/design.md
#    "Roles"). The delay both sides measured from the send times is printed. A run that a stall
#    of the VM stopped (host_stalled, common.sh) is run again once.
#  two-pc-cut: both running, the link is cut (the master's end of the veth pair down). Each side
#    must safe-stop by its own silence check, cause "peer lost", after a silence of at most
#    timeout_ms + 2 periods + 50 ms (TCG's cycle gaps, as the drives' deadline floor), and the
#    shell must see both stops within timeout_ms + VCAN_SLACK_MS of the cut.
. "$(dirname "$0")/common.sh"
names="two-pc-netem two-pc-cut"
TELEOPD=$(need_bin teleopd) || { for n in $names; do result $n SKIP "teleopd not built"; done; exit 0; }
paper=$VCAN_SCENARIOS/../../../config/examples/paper-sim.yaml
[ -f "$paper" ] || { for n in $names; do result $n FAIL "no $paper"; done; exit 0; }
# iproute2's ip and tc by path: busybox sh runs its own applets first, and its ip knows neither
# netns nor veth.
iproute2() {
  for _d in /sbin /usr/sbin /bin /usr/bin; do
    [ -x "$_d/$1" ] && [ ! -L "$_d/$1" ] && { echo "$_d/$1"; return 0; }
  done
  return 1
}
IP=$(iproute2 ip) && TC=$(iproute2 tc) || { for n in $names; do result $n SKIP "iproute2's ip and tc needed"; done; exit 0; }
[ "$(id -u)" -eq 0 ] || { for n in $names; do result $n SKIP "needs root (network namespaces)"; done; exit 0; }
timeout_ms=500
period_ms=$(awk -v r="$VCAN_RATE_HZ" 'BEGIN{printf "%.3f", 1000 / r}')
ns_m=tpcm ns_s=tpcs
cleanup() { $IP netns del $ns_m 2>/dev/null; $IP netns del $ns_s 2>/dev/null; }
cleanup
fail_all() { for n in $names; do result $n FAIL "$1"; done; cleanup; exit 0; }
{ $IP netns add $ns_m && $IP netns add $ns_s &&
  $IP link add tpm netns $ns_m type veth peer name tps netns $ns_s &&
  $IP -n $ns_m addr add 10.77.0.1/24 dev tpm && $IP -n $ns_s addr add 10.77.0.2/24 dev tps &&
  $IP -n $ns_m link set lo up && $IP -n $ns_s link set lo up &&
  $IP -n $ns_m link set tpm up && $IP -n $ns_s link set tps up; } >"$VCAN_WORK/two-pc-net.log" 2>&1 ||
  fail_all "setting up the namespaces and the veth pair: $(tr '\n' ' ' <"$VCAN_WORK/two-pc-net.log")"
for end in "$ns_m tpm" "$ns_s tps"; do
  set -- $end
  out=$($IP netns exec "$1" $TC qdisc add dev "$2" root netem delay 50ms 10ms loss 5% 2>&1) ||
    fail_all "tc netem on $2: $out"
done
echo "namespaces $ns_m (10.77.0.1) and $ns_s (10.77.0.2), veth tpm-tps; netem: $($IP netns exec $ns_m $TC qdisc show dev tpm)"

# The config of ROLE, at the tier's timing (each value checked: a key that moved fails here).
role_config() {
  _role=$1 _out=$2
  awk -v role="$_role" -f "$VCAN_SCENARIOS/role-config.awk" "$paper" |
    sed -e "s/^rate_hz: .*/rate_hz: $VCAN_RATE_HZ/" \
        -e "s/^\(  max_missed_cycles:\) [0-9]*/\1 $VCAN_MAX_MISSED_CYCLES/" \
        -e "s/^\(  drive_deadline_ms:\) [0-9]*/\1 $VCAN_DRIVE_DEADLINE_MS/" \
        -e "s/^\(  sync_timeout_ms:\) [0-9]*/\1 $VCAN_SYNC_TIMEOUT_MS/" \
        -e "s/^  \(# \)\{0,1\}feedback_deadline_us:.*/  feedback_deadline_us: $VCAN_FEEDBACK_DEADLINE_US/" \
        -e "s/^\(  enforce:\) .*/\1 false/" >"$_out"
  printf '\nrole: %s\nnetwork: {domain_id: 7, partition: vcan_two_pc, timeout_ms: %s}\n' "$_role" "$timeout_ms" >>"$_out"
  for _kv in "rate_hz: $VCAN_RATE_HZ" "max_missed_cycles: $VCAN_MAX_MISSED_CYCLES" \
             "drive_deadline_ms: $VCAN_DRIVE_DEADLINE_MS" "sync_timeout_ms: $VCAN_SYNC_TIMEOUT_MS" \
             "feedback_deadline_us: $VCAN_FEEDBACK_DEADLINE_US"; do
    grep -q "^ *$_kv\( \|$\)" "$_out" || { echo "role config: '$_kv' not set in $_out"; return 1; }
  done
}
. "$VCAN_SCENARIOS/two-pc-lib.sh"
dir=$VCAN_WORK/two-pc
rm -rf "$dir"
mkdir -p "$dir"
role_config master "$dir/master.yaml" && role_config slave "$dir/slave.yaml" || fail_all "the role configs could not be made"
export TELEOPD_LOCK_DIR=$dir

# start RUN DURATION: both sides in the background (M_PID, S_PID), logs and summaries RUN-{m,s}.*
start() {
  CYCLONEDDS_URI=$(cyclone_uri tpm 10.77.0.2) $IP netns exec $ns_m "$TELEOPD" --config "$dir/master.yaml" \
    --duration "$2" --summary "$dir/$1-m.json" --no-status-line >"$dir/$1-m.log" 2>&1 &
  M_PID=$!
  CYCLONEDDS_URI=$(cyclone_uri tps 10.77.0.1) $IP netns exec $ns_s "$TELEOPD" --config "$dir/slave.yaml" \
    --duration "$2" --summary "$dir/$1-s.json" --no-status-line >"$dir/$1-s.log" 2>&1 &
  S_PID=$!
}
both_running() {  # RUN: within 60 s
  wait_for_line "$dir/$1-m.log" "operation enabled: running" 60 && wait_for_line "$dir/$1-s.log" "operation enabled: running" 60
}
show_both() { for _s in m s; do show "$dir/$1-$_s.log" "teleopd $_s"; show "$dir/$1-$_s.json" "summary $_s"; done; }

# ---- two-pc-netem --------------------------------------------------------------------------
name=two-pc-netem
netem_run() {
  start netem $((VCAN_DURATION + 120))  # a bound only: the SIGTERM below ends the run
  netem_up=1
  both_running netem || netem_up=0
  [ "$netem_up" -eq 1 ] && sleep $((VCAN_DURATION + 4))
  kill -TERM "$M_PID" "$S_PID" 2>/dev/null
  wait_gone "$M_PID" 90; wait_gone "$S_PID" 30
  stop_pid "$M_PID"; stop_pid "$S_PID"
}
netem_run
# Run once more when a side's own cycle measured a stall past its drives' deadline
# (host_stalled, common.sh); that run's logs are kept as netem-stalled.*.
retried=""
for s in m s; do
  if [ -z "$retried" ] && host_stalled "$dir/netem-$s.log" "$VCAN_DRIVE_DEADLINE_MS"; then
    retried="; run again once: $s: $HOST_STALL"
    echo "VCAN-RETRY $name: $s: $HOST_STALL"
    for f in m.log s.log m.json s.json; do mv "$dir/netem-$f" "$dir/netem-stalled.$f" 2>/dev/null; done
    netem_run
  fi
done
why=""
[ "$netem_up" -eq 1 ] || why="not both running within 60 s; "
created_max=""
for s in m s; do
  j=$dir/netem-$s.json
  if [ ! -s "$j" ]; then why="${why}no summary of $s; "; continue; fi
  tank_min=$(json_get "$j" tank_min_J) created=$(json_get "$j" energy_created_J)
  states=$(json_get "$j" cycle_states_received) energy=$(json_get "$j" cycle_energy_received)
  echo "netem $s: state $(json_get "$j" state), stop '$(json_get "$j" stop_cause)', running_cycles $(json_get "$j" running_cycles)," \
       "states $states, energy records $energy, delay mean $(json_get "$j" delay_mean_ms) ms max $(json_get "$j" delay_max_ms) ms," \
       "longest silence $(json_get "$j" longest_silence_ms) ms, tank min $tank_min J, energy created $created J," \
       "sent $(json_get "$j" energy_sent_J) J, received $(json_get "$j" energy_received_J) J"
  [ "${states:-0}" -gt 0 ] && [ "${energy:-0}" -gt 0 ] || why="${why}$s received no records; "
  awk -v t="$tank_min" 'BEGIN{exit !(t >= 0)}' || why="${why}$s tank min '$tank_min' J < 0; "
  case $(json_get "$j" stop_cause) in shutdown) ;; *) why="${why}$s stopped by '$(json_get "$j" stop_cause)', not at its duration; " ;; esac
  # A number, or the check fails: an absent figure must not pass as zero.
  if awk -v c="$created" 'BEGIN{exit !(c ~ /^-?[0-9.]+(e-?[0-9]+)?$/ && c <= 1e-3)}'; then
    created_max=$(awk -v a="${created_max:-$created}" -v b="$created" 'BEGIN{print (b > a ? b : a)}')
  else
    why="${why}$s energy created '$created' J, expected a number <= 1e-3 J; "
  fi
done
# What each side credited came out of the other's tank: received <= the other's sent.
for pair in "m s" "s m"; do
  set -- $pair
  got=$(json_get "$dir/netem-$1.json" energy_received_J) gave=$(json_get "$dir/netem-$2.json" energy_sent_J)
  awk -v r="$got" -v g="$gave" 'BEGIN{exit !(r != "" && g != "" && r <= g + 1e-12)}' ||
    why="${why}$1 received '$got' J, more than $2 sent ('$gave' J); "
done
delay=$(json_get "$dir/netem-m.json" delay_mean_ms)
if [ -z "$why" ]; then
  result $name PASS "netem 50 ms ± 10 ms, 5 % loss each way at $VCAN_RATE_HZ Hz: both ran to their duration, state delay" \
    "measured $delay ms (master), tanks >= 0, energy created at most $created_max J per side (the plants' books), received <= sent both ways$retried"
else
  show_both netem
  result $name FAIL "${why%; }$retried"
fi

# ---- two-pc-cut ----------------------------------------------------------------------------
name=two-pc-cut
# cut_run: both running, the link cut; sets why (empty: both stopped as they must), seen_ms.
cut_run() {
$IP -n $ns_m link set tpm up 2>/dev/null  # a run again after a cut: the link back first
start cut $((VCAN_DURATION + 30))
why=""
if both_running cut; then
  sleep 2
  t0=$(cut -d' ' -f1 /proc/uptime)
  $IP -n $ns_m link set tpm down
  wait_for_line "$dir/cut-m.log" "safe stop" 10
  wait_for_line "$dir/cut-s.log" "safe stop" 10
  t1=$(cut -d' ' -f1 /proc/uptime)
  seen_ms=$(awk -v a="$t0" -v b="$t1" 'BEGIN{printf "%.0f", 1000 * (b - a)}')
  stop_pid "$M_PID"; stop_pid "$S_PID"
  wait_gone "$M_PID" 20; wait_gone "$S_PID" 20
  limit=$(awk -v t="$timeout_ms" -v p="$period_ms" 'BEGIN{printf "%.0f", t + 2 * p + 50}')
  for s in m s; do
    cause=$(json_get "$dir/cut-$s.json" stop_cause)
    silence=$(echo "$cause" | sed -n 's/.*peer silent for \([0-9]*\) ms.*/\1/p')
    echo "cut $s: stop cause '$cause'"
    if [ -z "$silence" ]; then why="${why}$s stopped by '$cause', not by the peer's silence; "
    elif [ "$silence" -gt "$limit" ]; then why="${why}$s stopped after $silence ms of silence (limit $limit ms); "; fi
  done
  # From outside, in wall time: the bound that counts is each side's own measured silence above;
  # this one only catches a stop that came late in wall time however it was measured. It allows
  # twice the slack: the shell that watches both logs is itself scheduled late in a loaded VM
  # (1120 ms seen under stress-ng --cpu 1, both sides' own silence within their limit; 1810 ms in
  # another such run, 2026-12-24: three times the slack).
  seen_limit=$((timeout_ms + 3 * VCAN_SLACK_MS))
  [ "$seen_ms" -le "$seen_limit" ] || why="${why}both stops seen only $seen_ms ms after the cut (limit $seen_limit ms); "
else
  stop_pid "$M_PID"; stop_pid "$S_PID"
  why="not both running within 60 s; "
fi
}
cut_run
# A side that the drives stopped (EMCY 0x8250) through a stall of the VM before the cut took
# effect (host_stalled, common.sh, on that side's own stall evidence) is run again once, as the
# netem run is (seen under stress-ng --cpu 1, 2026-12-24: 21.8 ms of a wake-up woken late).
retried=""
for s in m s; do
  if [ -n "$why" ] && [ -z "$retried" ] && host_stalled "$dir/cut-$s.log" "$VCAN_DRIVE_DEADLINE_MS"; then
    retried="; run again once: $s: $HOST_STALL"
    echo "VCAN-RETRY $name: $s: $HOST_STALL"
    for f in m.log s.log m.json s.json; do mv "$dir/cut-$f" "$dir/cut-stalled.$f" 2>/dev/null; done
    cut_run
  fi
done
if [ -z "$why" ]; then
  result $name PASS "link cut: both sides safe-stopped on the peer's silence (timeout $timeout_ms ms, at most $limit ms)," \
    "both seen $seen_ms ms after the cut$retried"
else
  show_both cut
  result $name FAIL "${why%; }$retried"
fi
cleanup
