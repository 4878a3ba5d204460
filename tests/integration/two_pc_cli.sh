#!/usr/bin/env bash
# role master and role slave as two teleopd processes on one host (issue 14), over Cyclone DDS
# (multicast off, unicast discovery to the peer's address, a domain and partition of this run):
# as root, each in its own network namespace, the two joined by a veth pair, as two PCs on a
# link; otherwise (no root, no `ip netns`) both on loopback, and it says so.
# Each drives its own side's emulated devices on an in-process sim bus (each emulator's plant has
# its own side's drives: the master's joint is the §V user's position source, the slave's meets
# the wall).
#   1. both run 6 s: both reach running, exchange records (summary peer counters > 0), both tanks >= 0,
#      no allocation in either cycle while running, each side stopped as asked or by the drives on
#      a stall its own accounting gives the host, no energy created on either side (each one's
#      plant truth net of what its tank received) and neither received more than the other sent;
#      then role local for 6 s: the §V figures side by side, the slave's reclaim within 10 % of local's;
#      (only when all three ran to their duration: a 37 ms stall under ctest -j2 once faulted run
#      1's master through the embedded default's 20 ms deadline; run 1 keeps it, because a
#      stall-tolerant 100 ms one leaves the limiter's stall reserve no torque to reclaim with);
#   2. kill -KILL the slave while both run: the master safe-stops with the peer-lost cause (runs 2
#      and 3 with drive monitors that outlast this shared host's stalls: they test the link);
#   3. (namespaces only) the link cut (the veth pair down) while both run: both safe-stop with the
#      peer-lost cause.
#   two_pc_cli.sh TELEOPD SOURCE_DIR
set -uo pipefail
teleopd=$1
src=$2
work=$(mktemp -d)
pids=()
ns_m=tpc$$m ns_s=tpc$$s veth_m=tpm$$ veth_s=tps$$
netns=0
cleanup() {
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null; done
  if [ "$netns" -eq 1 ]; then ip netns del "$ns_m" 2>/dev/null; ip netns del "$ns_s" 2>/dev/null; fi
  rm -rf "$work"
}
trap cleanup EXIT
export TELEOPD_LOCK_DIR=$work
# shellcheck source=../vcan/scenarios/two-pc-lib.sh
. "$src/tests/vcan/scenarios/two-pc-lib.sh"
if [ "$(id -u)" -eq 0 ] && ip netns add "$ns_m" 2>/dev/null; then
  netns=1
  ip netns add "$ns_s" && ip link add "$veth_m" netns "$ns_m" type veth peer name "$veth_s" netns "$ns_s" &&
    ip -n "$ns_m" addr add 10.77.0.1/24 dev "$veth_m" && ip -n "$ns_s" addr add 10.77.0.2/24 dev "$veth_s" &&
    ip -n "$ns_m" link set "$veth_m" up && ip -n "$ns_s" link set "$veth_s" up &&
    ip -n "$ns_m" link set lo up && ip -n "$ns_s" link set lo up || { echo "FAIL setting up the namespaces"; exit 1; }
  echo "two network namespaces joined by a veth pair: master 10.77.0.1 ($veth_m), slave 10.77.0.2 ($veth_s)"
  uri_m=$(cyclone_uri "$veth_m" 10.77.0.2) uri_s=$(cyclone_uri "$veth_s" 10.77.0.1)
else
  echo "not root or no ip netns: both on loopback"
  uri_m=$(cyclone_uri lo 127.0.0.1) uri_s=$uri_m
fi
# side m|s ARGS...: teleopd for that side (in its namespace), in the background; its pid in pids.
side() {
  local s=$1
  shift
  if [ "$netns" -eq 1 ]; then
    local ns=$ns_m uri=$uri_m
    [ "$s" = s ] && ns=$ns_s uri=$uri_s
    CYCLONEDDS_URI=$uri ip netns exec "$ns" "$teleopd" "$@" &
  else
    CYCLONEDDS_URI=$uri_m "$teleopd" "$@" &
  fi
  pids+=($!)
}
domain=$((200 + $$ % 30))
network="network: {domain_id: $domain, partition: two_pc_$$, timeout_ms: 100}"
paper=$src/config/examples/paper-sim.yaml
# Each side's devices only (the force sensor is the slave's).
# tolerant IN OUT: IN with stall-tolerant.sed's monitors, each key checked (one that moved fails here).
tolerant() {
  sed -f "$src/tests/integration/stall-tolerant.sed" "$1" >"$2"
  for key in "drive_deadline_ms: 100" "sync_timeout_ms: 250" "max_missed_cycles: 50"; do
    grep -q "^ *$key" "$2" || { echo "FAIL: '$key' not set in $2"; exit 1; }
  done
}
for role in master slave; do
  { awk -v role=$role -f "$src/tests/vcan/scenarios/role-config.awk" "$paper"
    printf '\nrole: %s\n%s\n' $role "$network"; } >"$work/$role.yaml"
  tolerant "$work/$role.yaml" "$work/$role-tolerant.yaml"
done
failures=0
fail() { echo "FAIL $*"; failures=$((failures + 1)); }
field() { sed -n "s/.*\"$2\": \([^,}]*\).*/\1/p" "$1" | head -1; }
# why_stopped JSON: nothing when the run stopped as asked (shutdown), or when the drives' monitors
# (EMCY 0x8250 / 0xFF01) stopped it on a stall that its own accounting gives the host and that
# lasted as long as the paper config's monitors (20 ms): docs/design.md "Whose stall". Otherwise
# says why that stop is a failure.
why_stopped() {
  python3 - "$1" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
cause, st = s["stop_cause"], s["stalls"]
own, host = st["longest_teleopd"], st["longest_host"]
if cause == "shutdown":
    sys.exit(0)
if ("0x8250" in cause or "0xFF01" in cause) and host["length_ms"] >= 20 and own["length_ms"] < 5:
    sys.exit(0)
print(f"stopped by {cause!r}; longest stall of the host's {host['length_ms']:.1f} ms (run delay {host['run_delay_ms']:.1f}, "
      f"woken late {host['woken_late_ms']:.1f}), of teleopd's own {own['length_ms']:.1f} ms (cpu {own['cpu_ms']:.1f})")
PY
}
wait_running() {  # LOG... : each says running within 30 s
  for _ in $(seq 300); do
    local all=1
    for log in "$@"; do grep -q "operation enabled: running" "$log" || all=0; done
    [ "$all" -eq 1 ] && return 0
    sleep 0.1
  done
  return 1
}

# 1. Both for 4 s after they are up.
side m --config "$work/master.yaml" --duration 6 --summary "$work/m.json" --no-status-line 2>"$work/m.log"
side s --config "$work/slave.yaml" --duration 6 --summary "$work/s.json" --no-status-line 2>"$work/s.log"
wait_running "$work/m.log" "$work/s.log" || fail "run 1: not both running: $(tail -3 "$work/m.log") / $(tail -3 "$work/s.log")"
wait "${pids[0]}" "${pids[1]}"
pids=()
for side in m s; do
  json=$work/$side.json
  if [ ! -s "$json" ]; then fail "run 1: no summary of $side"; cat "$work/$side.log"; continue; fi
  received=$(field "$json" received_state)
  energy=$(field "$json" received_energy)
  tank_min=$(field "$json" tank_min_J)
  running=$(field "$json" running_cycles)
  echo "run 1 $side: running_cycles $running, received_state $received, received_energy $energy, tank_min_J $tank_min," \
       "rms_force_error_N $(field "$json" rms_force_error_N), rms_position_error_m $(field "$json" rms_position_error_m)," \
       "reclaim_ratio $(field "$json" reclaim_ratio), delay_mean_ms $(field "$json" delay_mean_ms)," \
       "longest_silence_ms $(field "$json" longest_silence_ms), energy_created_J $(field "$json" energy_created_J), stop: $(field "$json" stop_cause)"
  [ "${received:-0}" -gt 0 ] && [ "${energy:-0}" -gt 0 ] && [ "${running:-0}" -gt 0 ] || fail "run 1 $side: no exchange"
  why=$(why_stopped "$json") || fail "run 1 $side: could not read the stop of $json"
  [ -z "$why" ] || fail "run 1 $side: $why"
  awk -v t="$tank_min" 'BEGIN { exit !(t >= 0) }' || fail "run 1 $side: tank_min_J $tank_min < 0"
  allocations=$(field "$json" cycle_allocations_while_running)
  [ "$allocations" = 0 ] || fail "run 1 $side: $allocations allocations in the cycle while running"
  # The plant's truth, net of what the tank received from the peer (docs/design.md "Roles").
  created=$(field "$json" energy_created_J)
  awk -v c="$created" 'BEGIN { exit !(c ~ /^-?[0-9.]+(e-?[0-9]+)?$/ && c <= 1e-3) }' ||
    fail "run 1 $side: energy_created_J '$created', expected a number <= 1e-3 J"
done
for pair in "m s" "s m"; do
  set -- $pair
  got=$(field "$work/$1.json" energy_received_J) gave=$(field "$work/$2.json" energy_sent_J)
  awk -v r="$got" -v g="$gave" 'BEGIN { exit !(r != "" && g != "" && r <= g + 1e-12) }' ||
    fail "run 1: $1 received '$got' J, more than $2 sent ('$gave' J)"
done
# §V of role local over the same time, for the figures side by side. Not a 10 % check: at the
# embedded default's 20 ms drive deadline (which this shared host needs in real time) the split
# and the local limiter differ by design; the 10 % check runs in virtual time at 2 ms
# (test_two_sides.cpp). The reclaim does not depend on it: within 10 % of local's, when all
# three ran to their duration, of a reclaim that works (local's above half).
"$teleopd" --config "$paper" --duration 6 --summary "$work/local.json" --no-status-line 2>"$work/local.log"
local_cause=$(field "$work/local.json" stop_cause)
why=$(why_stopped "$work/local.json") || fail "run 1 local: could not read the stop of local.json"
[ -z "$why" ] || fail "run 1 local: $why"
echo "run 1 local: rms_force_error_N $(field "$work/local.json" rms_force_error_N)," \
     "rms_position_error_m $(field "$work/local.json" rms_position_error_m), reclaim_ratio $(field "$work/local.json" reclaim_ratio), stop: $local_cause"
stops="$(field "$work/m.json" stop_cause) $(field "$work/s.json" stop_cause) $local_cause"
if [ "$stops" = '"shutdown" "shutdown" "shutdown"' ]; then
  awk -v two="$(field "$work/s.json" reclaim_ratio)" -v one="$(field "$work/local.json" reclaim_ratio)" \
    'BEGIN { exit !(one > 0.5 && two >= 0.9 * one && two <= 1.1 * one) }' ||
    fail "run 1: the slave reclaimed $(field "$work/s.json" reclaim_ratio) of its friction, local $(field "$work/local.json" reclaim_ratio)"
else
  echo "run 1: stopped by $stops (master, slave, local; a host stall past the drives' deadline, by its evidence): no reclaim comparison"
fi

# 2. The slave killed: the master stops on silence.
side m --config "$work/master-tolerant.yaml" --duration 20 --summary "$work/m2.json" --no-status-line 2>"$work/m2.log"
side s --config "$work/slave-tolerant.yaml" --duration 20 --no-status-line 2>"$work/s2.log"
if wait_running "$work/m2.log" "$work/s2.log"; then
  sleep 1
  kill -KILL "${pids[1]}"
  for _ in $(seq 50); do grep -q "safe stop" "$work/m2.log" && break; sleep 0.1; done
  kill -TERM "${pids[0]}"
  wait "${pids[0]}"
  cause=$(field "$work/m2.json" stop_cause)
  echo "run 2 master: stop_cause $cause"
  grep -q "peer lost: peer silent for" <<<"$cause" || fail "run 2: master's stop cause: $cause; log: $(tail -5 "$work/m2.log")"
else
  fail "run 2: not both running: $(tail -3 "$work/m2.log") / $(tail -3 "$work/s2.log")"
fi
pids=()

# 3. The link cut: each side stops on its own silence check.
if [ "$netns" -eq 1 ]; then
  side m --config "$work/master-tolerant.yaml" --duration 20 --summary "$work/m3.json" --no-status-line 2>"$work/m3.log"
  side s --config "$work/slave-tolerant.yaml" --duration 20 --summary "$work/s3.json" --no-status-line 2>"$work/s3.log"
  if wait_running "$work/m3.log" "$work/s3.log"; then
    sleep 1
    ip -n "$ns_m" link set "$veth_m" down
    for _ in $(seq 50); do grep -q "safe stop" "$work/m3.log" && grep -q "safe stop" "$work/s3.log" && break; sleep 0.1; done
    kill -TERM "${pids[@]}"
    wait "${pids[@]}"
    for s in m s; do
      cause=$(field "$work/${s}3.json" stop_cause)
      echo "run 3 $s (link cut): stop_cause $cause"
      grep -q "peer lost: peer silent for" <<<"$cause" || fail "run 3 $s: stop cause after the link cut: $cause"
    done
  else
    fail "run 3: not both running: $(tail -3 "$work/m3.log") / $(tail -3 "$work/s3.log")"
  fi
  pids=()
fi
[ "$failures" -eq 0 ]
