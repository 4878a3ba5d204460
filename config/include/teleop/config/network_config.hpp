#pragma once
// `role:` and the `network:` section (issue 14): a teleopd that drives both devices (local, the
// default), or one side of a master–slave pair on two PCs joined over DDS (drivers/network/).
//
//   role: master                 # local | master | slave
//   network:
//     domain_id: 0               # [0, 232]
//     partition: ""              # empty: the default partition (the only one ROS 2 uses)
//     topic_prefix: teleopd      # rt/<prefix>/<role>/state and rt/<prefix>/<role>/energy
//     timeout_ms: 50             # required: the peer silent this long is a safe stop
//     state: {reliability: best_effort, depth: 1}
//     energy: {reliability: reliable, depth: 64}
#include <cstdint>
#include <optional>

#include "teleop/drivers/network_settings.hpp"

namespace teleop::config {

struct TeleopdConfig;

enum class Role : std::uint8_t { local, master, slave };
[[nodiscard]] const char* to_string(Role role) noexcept;
// Whether a teleopd of this role drives that side's devices (role local: both; master or slave:
// its own). The config reader, the cycle and the calibration read it here.
[[nodiscard]] constexpr bool drives_side(Role role, bool master) noexcept {
  return role == Role::local || (role == Role::master) == master;
}
// The link's role; nullopt for local (no network).
[[nodiscard]] std::optional<drivers::LinkRole> link_role(Role role) noexcept;

// What the two sides' configurations must agree on for their DDS link to accept each other: the
// control rate, the joints, the network section and the protocol version (FNV-1a over a canonical
// text of the parsed values, so formatting and comments do not count). The cycle's integration may
// add to it what else both sides must share.
[[nodiscard]] std::uint64_t network_config_hash(const TeleopdConfig& config);

}  // namespace teleop::config
