#include "teleop/control/parameter_error.hpp"

#include <cmath>
#include <sstream>

namespace teleop::control {
namespace {
[[noreturn]] void fail(const std::string& name, double value, const char* expected) {
  std::ostringstream msg;
  msg.precision(17);
  msg << name << " = " << value << ": expected " << expected;
  throw ParameterError(msg.str());
}
}  // namespace

void require_finite(const std::string& name, double value) {
  if (!std::isfinite(value)) fail(name, value, "a finite number");
}

void require_non_negative(const std::string& name, double value) {
  if (!std::isfinite(value) || value < 0.0) fail(name, value, "a finite number >= 0");
}

void require_positive(const std::string& name, double value) {
  if (!std::isfinite(value) || value <= 0.0) fail(name, value, "a finite number > 0");
}

void require_at_least(const std::string& name, double value, double min) {
  if (!std::isfinite(value) || value < min) {
    std::ostringstream expected;
    expected << "a finite number >= " << min;
    fail(name, value, expected.str().c_str());
  }
}

void require_in_range(const std::string& name, long value, long min, long max) {
  if (value < min || value > max) {
    throw ParameterError(name + " = " + std::to_string(value) + ": expected an integer in [" +
                         std::to_string(min) + ", " + std::to_string(max) + "]");
  }
}

}  // namespace teleop::control
