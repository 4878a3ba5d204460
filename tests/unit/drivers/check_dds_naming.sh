#!/usr/bin/env bash
# The DDS link's naming as Cyclone's own tool sees it from another process: ddsperf (Debian's
# cyclonedds-tools has no topic lister) with Cyclone's discovery trace on, next to a slave link
# (dds_link_peer). Its SEDP lines name each discovered writer as partition.topic/type with its QoS:
# the state must be rt/teleopd/slave/state of type sensor_msgs::msg::dds_::JointState_, best
# effort, keep last 1; the energy rt/teleopd/slave/energy, teleopd::msg::dds_::Energy_, reliable,
# keep last 64.   check_dds_naming.sh PEER_EXECUTABLE
set -euo pipefail
peer=$1
out=$(mktemp -d)
pid=
trap '[ -n "$pid" ] && kill "$pid" 2>/dev/null; rm -rf "$out"' EXIT
domain=$((150 + $$ % 50))
# The peer sets its own loopback config (dds_link_test_env.hpp); ddsperf gets the same plus tracing.
"$peer" "$domain" "" 1234 >"$out/peer.log" 2>&1 &
pid=$!
export CYCLONEDDS_URI="<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>40</MaxAutoParticipantIndex><Peers><Peer Address=\"127.0.0.1\"/></Peers></Discovery><Tracing><Category>discovery</Category><OutputFile>$out/trace.log</OutputFile></Tracing></Domain></CycloneDDS>"
sleep 0.5
ddsperf -i "$domain" -D 3 pong >"$out/ddsperf.log" 2>&1 || true
fail=0
check() {  # TOPIC/TYPE RELIABILITY HISTORY
  local line
  line=$(grep -F "SEDP" "$out/trace.log" | grep -F " writer " | grep -m1 -F "(default).$1 " || true)
  if [ -z "$line" ]; then
    echo "FAIL: ddsperf did not discover a writer $1"; fail=1; return
  fi
  case "$line" in *" $2 volatile writer "*"$3,"*) echo "ok: $1 ($2, $3)" ;;
    *) echo "FAIL: $1 is not $2 with $3: $line"; fail=1 ;; esac
}
check rt/teleopd/slave/state/sensor_msgs::msg::dds_::JointState_ best-effort history=0:1
check rt/teleopd/slave/energy/teleopd::msg::dds_::Energy_ reliable history=0:64
[ "$fail" = 0 ] || { echo "--- SEDP lines:"; grep SEDP "$out/trace.log" | cut -c1-300 | head -20; }
exit "$fail"
