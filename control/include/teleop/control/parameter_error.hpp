#pragma once
// The one exception type of the control library. Thrown only by constructors and validate()
// functions (the configuration boundary), never by a step function. A teleop::Error of kind
// parameter (teleop/error.hpp).
#include <string>

#include "teleop/error.hpp"

namespace teleop::control {

class ParameterError : public Error {
 public:
  explicit ParameterError(const std::string& what) : Error(ErrorKind::parameter, what) {}
  explicit ParameterError(const char* what) : Error(ErrorKind::parameter, what) {}
};

// Each check names the parameter (e.g. "slave joint 0: friction.noise_sigma") and the value found.
void require_finite(const std::string& name, double value);
void require_non_negative(const std::string& name, double value);  // finite and >= 0
void require_positive(const std::string& name, double value);      // finite and > 0
void require_at_least(const std::string& name, double value, double min);  // finite and >= min
void require_in_range(const std::string& name, long value, long min, long max);

}  // namespace teleop::control
