#pragma once
// The station's inputs (station.inputs: the dead-man input, the clutch pedal), each a bit of a
// drive's 0x60FD in its TPDO3 (docs/design.md "The dead-man input").
#include <cstdint>

namespace teleop::daemon {

// One bit of a drive's 0x60FD as the cycle reads it, with the positions' held-sample grace: a
// TPDO3 that did not come is its last value for at most `grace` cycles in a row
// (safety.max_missed_cycles, as a held position), then `lost`. Real-time, allocation-free.
struct InputSample {
  bool on = false;    // the bit (the last one that came, while within the grace)
  bool lost = false;  // missing for more than the grace: the caller takes its safe side
};
class StationInputReader {
 public:
  StationInputReader() = default;
  explicit StationInputReader(unsigned bit) noexcept : bit_(bit) {}
  InputSample read(bool fresh, std::uint32_t digital_inputs, std::uint32_t grace) noexcept;

 private:
  unsigned bit_ = 0;
  std::uint32_t missed_ = 0;
  bool seen_ = false, on_ = false;
};

}  // namespace teleop::daemon
