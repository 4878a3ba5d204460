#include "teleop/daemon/run_state.hpp"

namespace teleop::daemon {

const char* to_string(StationCause cause) noexcept {
  switch (cause) {
    case StationCause::start: return "start";
    case StationCause::command: return "teleopctl";
    case StationCause::aligned: return "aligned";
    case StationCause::stop: return "stop";
    case StationCause::deadman_pressed: return "dead-man input pressed";
    case StationCause::deadman_released: return "dead-man input released";
    case StationCause::deadman_lost: return "dead-man input lost (no TPDO3)";
    case StationCause::clutch_pressed: return "clutch input pressed";
    case StationCause::clutch_released: return "clutch input released";
    case StationCause::clutch_lost: return "clutch input lost (no TPDO3): clutched";
  }
  return "unknown";
}

const char* to_string(InputState state) noexcept {
  switch (state) {
    case InputState::none: return "none";
    case InputState::pressed: return "pressed";
    case InputState::released: return "released";
    case InputState::lost: return "lost";
  }
  return "unknown";
}

const char* engage_refusal(InputState state) noexcept {
  switch (state) {
    case InputState::none:
    case InputState::pressed: return nullptr;
    case InputState::released: return "engage refused: the dead-man input is released (press it: the station engages by itself)";
    case InputState::lost:
      return "engage refused: the dead-man input is lost (its drive's TPDO3 does not come) and counts as released";
  }
  return "engage refused: the dead-man input is in an unknown state";
}

const char* to_string(RunState state) noexcept {
  switch (state) {
    case RunState::starting: return "starting";
    case RunState::running: return "running";
    case RunState::degraded: return "degraded";
    case RunState::safe_stop: return "safe_stop";
    case RunState::stopping: return "stopping";
    case RunState::stopped: return "stopped";
  }
  return "?";
}

}  // namespace teleop::daemon
