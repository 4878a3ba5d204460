#include "teleop/drivers/force_sensor.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace teleop::drivers {
namespace {
[[noreturn]] void invalid(const ForceSensorConfig& config, const std::string& what) {
  throw std::invalid_argument("force sensor node " + std::to_string(config.node) + ": " + what);
}
}  // namespace

ForceSensorClient::ForceSensorClient(const ForceSensorConfig& config)
    : config_(config),
      bytes_per_axis_(config.raw_type == ForceRawType::i16 ? 2 : 4),
      axes_per_frame_(CanFrame::kClassicMaxData / bytes_per_axis_),
      frame_count_((config.axes + axes_per_frame_ - 1) / axes_per_frame_) {
  if (config.node < 1 || config.node > 127) invalid(config, "node id must be 1..127");
  if (config.axes < 1 || config.axes > ForceSensorConfig::kMaxAxes)
    invalid(config, "axes must be 1..6");
  if (config.first_tpdo < 1 || config.first_tpdo > 4) invalid(config, "first_tpdo must be 1..4");
  if (config.first_tpdo - 1 + frame_count_ > 4) {
    invalid(config, std::to_string(config.axes) + " axes need " + std::to_string(frame_count_) +
                        " TPDOs starting at TPDO" + std::to_string(config.first_tpdo) +
                        ", beyond TPDO4");
  }
  for (std::size_t axis = 0; axis < config.axes; ++axis) {
    if (!std::isfinite(config.scale[axis]) || config.scale[axis] == 0 ||
        !std::isfinite(config.offset[axis])) {
      invalid(config, "axis " + std::to_string(axis) +
                          ": scale must be finite and non-zero, offset finite");
    }
  }
  for (std::size_t frame = 0; frame < frame_count_; ++frame) {
    cob_ids_[frame] = static_cast<std::uint16_t>(
        config.cob_ids.tpdo_base[config.first_tpdo - 1 + frame] + config.node);
  }
}

void ForceSensorClient::begin_cycle() noexcept {
  if (cycle_started_)
    sample_.cycles_without_update = sample_.fresh ? 0 : sample_.cycles_without_update + 1;
  cycle_started_ = true;
  sample_.fresh = false;
  received_mask_ = 0;
}

ForceFeed ForceSensorClient::on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept {
  if (const auto hb = canopen::decode_heartbeat(frame, config_.cob_ids); hb && hb->node == config_.node) {
    return ForceFeed::state;  // its boot-up and heartbeats: known traffic, nothing to do
  }
  std::size_t index = frame_count_;
  for (std::size_t i = 0; i < frame_count_; ++i) {
    if (frame.id == cob_ids_[i]) index = i;
  }
  if (index == frame_count_ || frame.extended) return ForceFeed::not_for_us;
  const std::size_t first_axis = index * axes_per_frame_;
  const std::size_t axes_here =
      config_.axes - first_axis < axes_per_frame_ ? config_.axes - first_axis : axes_per_frame_;
  if (frame.remote || frame.error || frame.fd || frame.size != axes_here * bytes_per_axis_) {
    ++counters_.malformed;
    return ForceFeed::malformed;
  }
  for (std::size_t k = 0; k < axes_here; ++k) {
    const std::uint8_t* bytes = &frame.data[k * bytes_per_axis_];
    std::int32_t raw = 0;
    if (bytes_per_axis_ == 2) {
      raw = static_cast<std::int16_t>(static_cast<std::uint16_t>(bytes[0] | (bytes[1] << 8U)));
    } else {
      raw = static_cast<std::int32_t>(static_cast<std::uint32_t>(bytes[0]) |
                                      (static_cast<std::uint32_t>(bytes[1]) << 8U) |
                                      (static_cast<std::uint32_t>(bytes[2]) << 16U) |
                                      (static_cast<std::uint32_t>(bytes[3]) << 24U));
    }
    const std::size_t axis = first_axis + k;
    sample_.raw[axis] = raw;
    sample_.force[axis] = static_cast<double>(raw) * config_.scale[axis] + config_.offset[axis];
  }
  ++counters_.frames;
  received_mask_ = static_cast<std::uint8_t>(received_mask_ | (1U << index));
  sample_.fresh = received_mask_ == (1U << frame_count_) - 1U;
  sample_.received_ns = now_ns;
  return ForceFeed::updated;
}

}  // namespace teleop::drivers
