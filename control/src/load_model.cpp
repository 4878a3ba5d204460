#include "teleop/control/load_model.hpp"

#include "teleop/control/parameter_error.hpp"

namespace teleop::control {

void LoadModel::validate(const std::string& where) const {
  require_finite(where + ".offset", offset);
  require_finite(where + ".gravity.amplitude", amplitude);
  require_finite(where + ".gravity.phase", phase);
  require_non_negative(where + ".error_bound", error_bound);
}

}  // namespace teleop::control
