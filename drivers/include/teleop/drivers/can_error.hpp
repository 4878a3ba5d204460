#pragma once
// The one exception type of the CAN transport. Thrown only at the start-up boundary (opening a
// socket, configuring a link); nothing that runs in the cycle throws. A teleop::Error of kind can.
// (The drivers' other start-up refusals, of a setting they cannot work with, are teleop::Errors of
// kind parameter.)
#include <string>
#include <string_view>

#include "teleop/error.hpp"

namespace teleop::drivers {

class CanError : public Error {
 public:
  // what() reads "<interface>: <reason>", e.g. "vcan0: no such interface".
  CanError(std::string_view interface, std::string_view reason, int system_error = 0);

  [[nodiscard]] const std::string& interface() const noexcept { return interface_; }
  // The errno behind the failure, 0 when the failure was not a system call's.
  [[nodiscard]] int system_error() const noexcept { return system_error_; }

 private:
  std::string interface_;
  int system_error_;
};

}  // namespace teleop::drivers
