#include "teleop/drivers/can_error.hpp"

namespace teleop::drivers {

namespace {
std::string compose(std::string_view interface, std::string_view reason) {
  std::string text(interface.empty() ? std::string_view{"(no interface)"} : interface);
  text += ": ";
  text += reason;
  return text;
}
}  // namespace

CanError::CanError(std::string_view interface, std::string_view reason, int system_error)
    : Error(ErrorKind::can, compose(interface, reason)),
      interface_(interface),
      system_error_(system_error) {}

}  // namespace teleop::drivers
