#include "teleop/daemon/run_state.hpp"

namespace teleop::daemon {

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
