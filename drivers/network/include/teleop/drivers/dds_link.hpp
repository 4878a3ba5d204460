#pragma once
// The network between a master and a slave teleopd (issue 14), on Eclipse Cyclone DDS.
//
// Two topics per direction, named after the sender (network_settings.hpp):
//   rt/<prefix>/<role>/state   sensor_msgs::msg::dds_::JointState_ (ROS 2's JointState, IDL in
//                              drivers/network/idl): position, velocity, and in effort the
//                              transparency layer's desired forces. header.stamp is the send time
//                              (CLOCK_REALTIME); header.frame_id carries what JointState has no
//                              field for: "teleopd;seq=N;hash=H;proto=P" (H the config hash in
//                              16 hex digits). A ROS 2 machine reads it as a JointState.
//   rt/<prefix>/<role>/energy  teleopd::msg::dds_::Energy_: one energy quantum per record, with
//                              its sequence number, send time, config hash and protocol.
//
// A network thread owns every DDS entity. The real-time cycle talks to it only through bounded
// lock-free SPSC rings: try_push_* and poll_* never block, allocate or make a system call, and a
// full ring refuses the record and counts it. One thread may push and one may poll (the cycle
// does both). The link refuses, and counts, every record of a peer with another config hash or
// protocol version: such records are neither delivered nor count as the peer being alive.
#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "teleop/drivers/network_settings.hpp"

namespace teleop::drivers {

struct DdsLinkSettings {
  LinkRole role = LinkRole::master;
  NetworkSettings network;
  std::uint64_t config_hash = 0;  // what both sides' configs must agree on (the caller's hash)
  std::uint32_t protocol = kNetworkProtocolVersion;  // another value only to test the refusal
  // How often the network thread looks for records to send (the cycle cannot wake it without a
  // system call): the most a record waits in the ring. Received samples wake it at once.
  std::int64_t send_poll_ns = 200'000;
};

struct StateMessage {
  std::uint64_t sequence = 0;
  // CLOCK_REALTIME of the sample at the sender (clocks synchronized by chrony or PTP); 0 on a push:
  // the network thread stamps the time it writes the record.
  std::int64_t send_time_ns = 0;
  std::int64_t receive_time_ns = 0;  // CLOCK_REALTIME when the link took it (received records)
  std::uint8_t joints = 0;           // [0, kMaxLinkJoints]
  std::array<double, kMaxLinkJoints> position{}, velocity{}, effort{};  // SI; effort: desired forces
};

struct EnergyMessage {
  // The fields of control::EnergyRecord (control/energy_exchange.hpp), which the cycle maps 1:1.
  std::uint64_t sequence = 0;   // per sender, the receiver credits each at most once
  double quantum_J = 0.0;       // taken out of the sender's tank when it was pushed
  double sender_tank_J = 0.0;   // a hint for the peer's policy, never credited
  std::uint64_t acknowledged = 0;
  std::int64_t send_time_ns = 0;     // as StateMessage
  std::int64_t receive_time_ns = 0;  // as StateMessage
};

struct DdsLinkCounters {
  std::uint64_t sent_state = 0, sent_energy = 0;          // written to DDS
  std::uint64_t received_state = 0, received_energy = 0;  // accepted from the peer
  std::uint64_t dropped_outgoing_state = 0, dropped_outgoing_energy = 0;  // the ring to DDS was full
  std::uint64_t dropped_incoming_state = 0, dropped_incoming_energy = 0;  // the ring to the cycle was full
  std::uint64_t refused = 0;     // records of a peer with another config hash or protocol, or malformed
  std::uint64_t write_errors = 0;  // dds_write failed (the record is lost)
};

class DdsLink {
 public:
  // Creates the participant, topics, writers and readers and starts the network thread; throws
  // teleop::Error (parameter for bad settings, system when DDS refuses). Start-up only.
  explicit DdsLink(const DdsLinkSettings& settings);
  ~DdsLink();
  DdsLink(const DdsLink&) = delete;
  DdsLink& operator=(const DdsLink&) = delete;

  // ---- real-time side: noexcept, no allocation, no lock, no system call ----
  // Into the ring to the network thread; false when it is full (counted). A refused energy
  // record is lost: the caller has taken it out of its tank already, which is safe.
  [[nodiscard]] bool try_push_state(const StateMessage& message) noexcept;
  [[nodiscard]] bool try_push_energy(const EnergyMessage& message) noexcept;
  // The oldest record received and not yet polled; false when there is none. The cycle drains
  // the states each period and uses the newest; every energy record counts (deduplicated by
  // sequence number by the receiver: the link passes on what DDS delivers).
  [[nodiscard]] bool poll_state(StateMessage& out) noexcept;
  [[nodiscard]] bool poll_energy(EnergyMessage& out) noexcept;
  // CLOCK_MONOTONIC of the last record accepted from the peer (either topic); 0 before the first.
  // The cycle's network.timeout_ms check.
  [[nodiscard]] std::int64_t last_receive_ns() const noexcept;
  // Records refused (another config hash or protocol, malformed); the reason: last_refusal().
  [[nodiscard]] std::uint64_t refused() const noexcept;
  [[nodiscard]] DdsLinkCounters counters() const noexcept;
  // Peer writers DDS has matched to this side's readers (state + energy): discovery's progress.
  [[nodiscard]] int matched_peer_writers() const noexcept;

  // ---- not for the cycle (takes a lock) ----
  // Why the last refused record was refused, for the log; empty when none was.
  [[nodiscard]] std::string last_refusal() const;
  [[nodiscard]] const DdsLinkSettings& settings() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The state's header.frame_id for a record ("teleopd;seq=N;hash=H;proto=P"), and its reading;
// false when `frame_id` is not teleopd's.
[[nodiscard]] std::string state_frame_id(std::uint64_t sequence, std::uint64_t config_hash, std::uint32_t protocol);
[[nodiscard]] bool parse_state_frame_id(const char* frame_id, std::uint64_t& sequence, std::uint64_t& config_hash,
                                        std::uint32_t& protocol) noexcept;

}  // namespace teleop::drivers
