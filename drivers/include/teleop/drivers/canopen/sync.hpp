#pragma once
// SYNC producer (thin): the frame is built once, each send() is one bus write. Real-time safe.
#include <cstdint>

#include "teleop/drivers/can_bus.hpp"
#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers::canopen {

class SyncProducer {
 public:
  explicit SyncProducer(const CobIds& ids = {}) noexcept : frame_(encode_sync(ids)) {}

  [[nodiscard]] SendStatus send(CanBus& bus) noexcept {
    const SendStatus status = bus.send(frame_);
    if (status == SendStatus::sent) {
      ++sent_;
    } else {
      ++failed_;
    }
    return status;
  }
  [[nodiscard]] const CanFrame& frame() const noexcept { return frame_; }
  [[nodiscard]] std::uint64_t sent() const noexcept { return sent_; }
  [[nodiscard]] std::uint64_t failed() const noexcept { return failed_; }

 private:
  CanFrame frame_;
  std::uint64_t sent_ = 0;
  std::uint64_t failed_ = 0;
};

}  // namespace teleop::drivers::canopen
