#include "teleop/daemon/stop_message.hpp"

#include <cstdio>

namespace teleop::daemon {
namespace {

std::string no_fresh_feedback(const StopContext& context) {
  return ": no feedback within the feedback deadline (" + std::to_string(context.feedback_deadline_us) +
         " us after the SYNC) in any cycle: silent, or answering later than that (check its response_us and "
         "canopen.feedback_deadline_us against --check-config's timeline)";
}

}  // namespace

std::string format_stop_message(const StopRecord& r, const StopContext& context) {
  if (r.cause == StopCause::none) return {};
  std::string message = to_string(r.cause);
  if (r.axis >= 0) {
    message += std::string(": ") + (context.master ? "master" : "slave") + " axis " + std::to_string(context.joint);
    // The drive's own account when it is the cause (a drive may also fail later, during the stop
    // sequence, and that is not why the stop happened).
    if (r.drive_failure && context.drive) {
      message += ": " + drivers::cia402::DriveClient::describe_failure(context.drive->config(), r.failure);
    }
    if (r.emcy) message += ": " + drivers::canopen::describe(*r.emcy);
    if (r.cause == StopCause::joint_limit) {
      char text[96];
      std::snprintf(text, sizeof text, ": position %.4g, past the hard limit %.4g", r.position, r.hard_limit);
      message += text;
    }
    if (r.no_fresh_feedback) message += no_fresh_feedback(context);
  } else if (r.no_fresh_feedback) {
    message += ": force sensor" + no_fresh_feedback(context);
  } else if (r.cause == StopCause::startup_timeout || (r.cause == StopCause::feedback_lost && context.force_sensor)) {
    message += ": force sensor silent";
  } else if (r.cause == StopCause::peer_lost) {
    message += ": peer silent for " + std::to_string(r.peer_silence_ns / 1'000'000) + " ms (network.timeout_ms " +
               std::to_string(context.peer_timeout_ns / 1'000'000) + ")";
  } else if (r.cause == StopCause::peer_refused && context.peer_refusal) {
    message += ": " + *context.peer_refusal;
  }
  return message;
}

}  // namespace teleop::daemon
