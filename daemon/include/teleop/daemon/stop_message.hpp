#pragma once
// What Teleoperation::stop_message() says: the record the cycle copies when it stops (under a
// seqlock), and its text. Formatting is not real-time (it allocates): any thread but the cycle's.
#include <cstdint>
#include <optional>
#include <string>

#include "teleop/daemon/stop_cause.hpp"
#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/cia402/drive.hpp"

namespace teleop::daemon {

struct StopRecord {
  StopCause cause = StopCause::none;
  int axis = -1;               // the axis that caused it, -1 = none in particular
  bool drive_failure = false;  // `failure` is the cause's own account
  drivers::cia402::Failure failure;
  std::optional<drivers::canopen::Emcy> emcy;  // the EMCY that was the cause
  std::int64_t peer_silence_ns = 0;            // peer_lost: how long the peer had been silent
  // startup_timeout with every drive enabled: the feedback of `axis` (or, with axis -1, the force
  // sensor's) never came within the feedback deadline. Silent and late look the same here.
  bool no_fresh_feedback = false;
  double position = 0.0;                       // joint_limit: the joint's position (SI)
  double hard_limit = 0.0;                     // joint_limit: the limit + overtravel it passed
};

// What the text names besides the record.
struct StopContext {
  // The axis the record names (record.axis >= 0): its side, joint and drive.
  bool master = true;
  int joint = 0;
  const drivers::cia402::DriveClient* drive = nullptr;
  bool force_sensor = false;
  std::uint32_t feedback_deadline_us = 0;     // canopen.feedback_deadline_us, as the cycle uses it
  std::int64_t peer_timeout_ns = 0;           // network.timeout_ms
  std::optional<std::string> peer_refusal;    // peer_refused: the link's last refusal, if there is a link
};

// Empty for StopCause::none.
[[nodiscard]] std::string format_stop_message(const StopRecord& r, const StopContext& context);

}  // namespace teleop::daemon
