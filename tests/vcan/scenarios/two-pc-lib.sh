# Shared by scenario 9 and tests/integration/two_pc_cli.sh (POSIX sh): two teleopd processes as
# two PCs, each in its own network namespace.

# cyclone_uri INTERFACE PEER_ADDRESS: CYCLONEDDS_URI for one side: that interface only, no
# multicast (as across sites), the peer's address for discovery, room for a few participants.
cyclone_uri() {
  echo "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"$1\"/></Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>40</MaxAutoParticipantIndex><Peers><Peer Address=\"$2\"/></Peers></Discovery></Domain></CycloneDDS>"
}
