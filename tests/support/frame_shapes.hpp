#pragma once
// Test helper: frames of every size on one COB-ID whose first byte is one the CANopen services
// decode (an NMT state for a heartbeat, an SDO download response, an SDO abort); EMCYs and PDOs
// take any bytes. For checking which ids a client acts on.
#include <cstdint>
#include <vector>

#include "teleop/drivers/can_frame.hpp"

namespace teleop::test {

inline std::vector<drivers::CanFrame> frame_shapes_on(std::uint32_t id, std::uint8_t second_byte) {
  std::vector<drivers::CanFrame> frames;
  for (std::uint8_t size = 0; size <= 8; ++size) {
    for (std::uint8_t first : {std::uint8_t{0x05}, std::uint8_t{0x60}, std::uint8_t{0x80}}) {
      drivers::CanFrame f;
      f.id = id;
      f.size = size;
      f.data[0] = first;
      f.data[1] = second_byte;
      frames.push_back(f);
    }
  }
  return frames;
}

}  // namespace teleop::test
