#include "teleop/sim/channel_model.hpp"

#include "teleop/control/parameter_error.hpp"

namespace teleop::sim {

void ChannelSettings::validate(const std::string& where) const {
  control::require_non_negative(where + ".delay", delay_s);
  for (const auto& [name, value] : {std::pair{".jitter", jitter}, std::pair{".loss", loss},
                                    std::pair{".duplicate", duplicate}}) {
    if (!(value >= 0.0 && value <= 1.0)) {
      throw control::ParameterError(where + name + " = " + std::to_string(value) + ": expected in [0, 1]");
    }
  }
}

}  // namespace teleop::sim
