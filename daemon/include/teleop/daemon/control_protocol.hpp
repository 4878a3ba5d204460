#pragma once
// The control socket's wire format, one implementation for the server (teleopd) and the client
// (teleopctl): one JSON object per line each way. Requests: "status", "stop", "enable",
// "set KEY VALUE", "tunables", "subscribe" (a stream: control_server.hpp); responses: {"ok":true,...} or {"ok":false,"error":"..."}. The client's reader
// is in control_client.hpp. This library (teleop::control_protocol) links nothing of the cycle,
// the configuration, CAN or DDS: teleopctl is built from it alone.
#include <cstddef>
#include <string>
#include <string_view>

#include "teleop/daemon/control_api.hpp"

namespace teleop::daemon {

inline constexpr const char* kDefaultControlSocket = "/run/teleopd/teleopd.sock";
inline constexpr const char* kControlGroup = "teleopd";
inline constexpr std::size_t kMaxRequestLine = 4096;

[[nodiscard]] std::string status_json(const StatusSnapshot& status);
[[nodiscard]] std::string result_json(const CommandResult& result);
// {"ok":true,"tunables":[{"key":..,"unit":..,"min":..,"max":..,"magnitude":..,"per_joint":..,
// "switch":..,"what":..,"values":[..]},...]}
[[nodiscard]] std::string tunables_json(const std::vector<TunableInfo>& tunables);
[[nodiscard]] std::string error_json(std::string_view message);

}  // namespace teleop::daemon
