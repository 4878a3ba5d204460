#include "teleop/drivers/force_sensor.hpp"

#include <cmath>
#include <string>

#include "teleop/error.hpp"

namespace teleop::drivers {
namespace {
[[noreturn]] void invalid(const ForceSensorConfig& config, const std::string& what) {
  throw Error(ErrorKind::parameter,
              "force sensor node " + std::to_string(config.node) + ": " + what);
}

std::uint8_t raw_bits(ForceRawType type) noexcept { return type == ForceRawType::i16 ? 16 : 32; }
}  // namespace

ForceSensorClient::ForceSensorClient(const ForceSensorConfig& config)
    : config_(config),
      axes_per_frame_(CanFrame::kClassicMaxData * 8U / raw_bits(config.raw_type)),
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
    canopen::PdoMapping& mapping = tpdos_[frame];
    mapping.cob_id = static_cast<std::uint16_t>(
        config.cob_ids.tpdo_base[config.first_tpdo - 1 + frame] + config.node);
    const std::size_t first_axis = frame * axes_per_frame_;
    const std::size_t axes_here =
        config.axes - first_axis < axes_per_frame_ ? config.axes - first_axis : axes_per_frame_;
    for (std::size_t k = 0; k < axes_here; ++k) {
      mapping.entries[k] = {0, 0, raw_bits(config.raw_type), true};  // no object: raw values
    }
    mapping.count = static_cast<std::uint8_t>(axes_here);
  }
}

void ForceSensorClient::begin_cycle() noexcept {
  sample_.fresh = false;
  received_mask_ = 0;
}

ForceFeed ForceSensorClient::on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept {
  if (const auto hb = canopen::decode_heartbeat(frame, config_.cob_ids); hb && hb->node == config_.node) {
    return ForceFeed::state;  // its boot-up and heartbeats: known traffic, nothing to do
  }
  std::size_t index = frame_count_;
  for (std::size_t i = 0; i < frame_count_; ++i) {
    if (frame.id == tpdos_[i].cob_id) index = i;
  }
  if (index == frame_count_ || frame.extended) return ForceFeed::not_for_us;
  const canopen::PdoMapping& mapping = tpdos_[index];
  std::array<std::int64_t, canopen::PdoMapping::kMaxEntries> raw{};
  if (!canopen::decode_pdo(mapping, frame, raw)) {  // wrong size or flags
    ++counters_.malformed;
    return ForceFeed::malformed;
  }
  for (std::size_t k = 0; k < mapping.count; ++k) {
    const std::size_t axis = index * axes_per_frame_ + k;
    sample_.raw[axis] = static_cast<std::int32_t>(raw[k]);  // sign-extended from i16 or i32
    sample_.force[axis] = static_cast<double>(raw[k]) * config_.scale[axis] + config_.offset[axis];
  }
  ++counters_.frames;
  received_mask_ = static_cast<std::uint8_t>(received_mask_ | (1U << index));
  sample_.fresh = received_mask_ == (1U << frame_count_) - 1U;
  sample_.received_ns = now_ns;
  return ForceFeed::updated;
}

}  // namespace teleop::drivers
