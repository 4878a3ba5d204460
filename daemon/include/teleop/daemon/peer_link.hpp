#pragma once
// The cycle's view of the network to the other side of a master–slave pair (role master or
// slave, issue 14): the DDS link (drivers/network/dds_link.hpp) in teleopd, an in-memory pair in
// tests. Real-time calls are noexcept and never block, allocate or make a system call.
#include <cstdint>
#include <string>

#include "teleop/drivers/dds_link.hpp"

namespace teleop::daemon {

class PeerLink {
 public:
  virtual ~PeerLink() = default;
  // ---- real-time ----
  [[nodiscard]] virtual bool try_push_state(const drivers::StateMessage& message) noexcept = 0;
  [[nodiscard]] virtual bool try_push_energy(const drivers::EnergyMessage& message) noexcept = 0;
  [[nodiscard]] virtual bool poll_state(drivers::StateMessage& out) noexcept = 0;
  [[nodiscard]] virtual bool poll_energy(drivers::EnergyMessage& out) noexcept = 0;
  // Records of a peer refused so far (another config hash or protocol, malformed).
  [[nodiscard]] virtual std::uint64_t refused() const noexcept = 0;
  // ---- not real-time (may take a lock) ----
  [[nodiscard]] virtual std::string last_refusal() const = 0;
};

// The DDS link as the cycle's PeerLink.
class DdsPeerLink final : public PeerLink {
 public:
  explicit DdsPeerLink(const drivers::DdsLinkSettings& settings) : link_(settings) {}
  bool try_push_state(const drivers::StateMessage& m) noexcept override { return link_.try_push_state(m); }
  bool try_push_energy(const drivers::EnergyMessage& m) noexcept override { return link_.try_push_energy(m); }
  bool poll_state(drivers::StateMessage& out) noexcept override { return link_.poll_state(out); }
  bool poll_energy(drivers::EnergyMessage& out) noexcept override { return link_.poll_energy(out); }
  [[nodiscard]] std::uint64_t refused() const noexcept override { return link_.refused(); }
  [[nodiscard]] std::string last_refusal() const override { return link_.last_refusal(); }
  [[nodiscard]] const drivers::DdsLink& link() const noexcept { return link_; }

 private:
  drivers::DdsLink link_;
};

}  // namespace teleop::daemon
