#include "teleop/daemon/station_input.hpp"

namespace teleop::daemon {

InputSample StationInputReader::read(bool fresh, std::uint32_t digital_inputs, std::uint32_t grace) noexcept {
  if (fresh) {
    missed_ = 0;
    seen_ = true;
    on_ = ((digital_inputs >> bit_) & 1U) != 0;
  } else if (missed_ <= grace) {
    ++missed_;  // counts up to one past the grace: lost from then on, until a TPDO3 comes
  }
  return {.on = on_, .lost = !seen_ || missed_ > grace};
}

}  // namespace teleop::daemon
