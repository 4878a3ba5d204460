#include "teleop/sim/force_sensor_node.hpp"

#include <cmath>
#include <limits>

namespace teleop::sim {
namespace {
using drivers::CanFrame;
using drivers::canopen::NmtCommand;
using drivers::canopen::NmtState;
}  // namespace

ForceSensorNode::ForceSensorNode(drivers::CanBus& bus, const drivers::ForceSensorConfig& config)
    : bus_(bus), config_(config) {
  // The client's constructor holds the validation and the frame layout: one place for both sides.
  const drivers::ForceSensorClient layout(config);
  frame_count_ = layout.frame_count();
  for (std::size_t frame = 0; frame < frame_count_; ++frame) tpdos_[frame] = layout.tpdo(frame);
}

void ForceSensorNode::send(const CanFrame& frame) noexcept {
  if (bus_.send(frame) != drivers::SendStatus::sent) ++counters_.send_failures;
}

void ForceSensorNode::boot() noexcept {
  send(drivers::canopen::encode_heartbeat({config_.node, NmtState::boot_up}, config_.cob_ids));
  nmt_ = NmtState::operational;  // self-starting
}

void ForceSensorNode::power_on() noexcept {
  powered_ = true;
  boot();
}

FrameFeed ForceSensorNode::on_frame(const CanFrame& frame) noexcept {
  if (!powered_ || frame.error || frame.extended) return FrameFeed::not_for_us;
  const drivers::canopen::CobIds& ids = config_.cob_ids;
  FrameFeed feed = FrameFeed::not_for_us;
  if (frame.id == ids.nmt) {
    const auto message = drivers::canopen::decode_nmt(frame, ids);
    if (!message) {
      feed = FrameFeed::malformed;
    } else if (message->node == 0 || message->node == config_.node) {
      switch (message->command) {
        case NmtCommand::reset_node:
        case NmtCommand::reset_communication: boot(); break;
        case NmtCommand::start: nmt_ = NmtState::operational; break;
        case NmtCommand::stop: nmt_ = NmtState::stopped; break;
        case NmtCommand::enter_pre_operational: nmt_ = NmtState::pre_operational; break;
      }
      feed = FrameFeed::handled;
    }
  } else if (frame.id == ids.sdo_request_base + config_.node) {
    const auto decoded = drivers::canopen::decode_sdo(frame, ids);
    if (!decoded) {
      feed = FrameFeed::malformed;
    } else if (nmt_ == NmtState::stopped) {
      feed = FrameFeed::unexpected;
    } else {
      if (decoded->message.kind != drivers::canopen::SdoKind::abort) {
        drivers::canopen::SdoMessage abort{drivers::canopen::SdoKind::abort, config_.node,
                                           decoded->message.index, decoded->message.subindex, 0, 0,
                                           drivers::canopen::sdo_abort::no_object};
        send(drivers::canopen::encode_sdo(abort, false, ids));
      }
      feed = FrameFeed::handled;
    }
  } else {
    for (std::size_t frame_index = 0; frame_index < frame_count_; ++frame_index) {
      if (frame.id == tpdos_[frame_index].cob_id) feed = FrameFeed::unexpected;  // id collision
    }
  }
  switch (feed) {
    case FrameFeed::handled: ++counters_.frames_handled; break;
    case FrameFeed::malformed: ++counters_.malformed; break;
    case FrameFeed::unexpected: ++counters_.unexpected; break;
    default: break;
  }
  return feed;
}

void ForceSensorNode::set_force(std::size_t axis, double force) noexcept {
  if (axis >= config_.axes) return;
  const double raw = std::round((force - config_.offset[axis]) / config_.scale[axis]);
  const bool narrow = config_.raw_type == drivers::ForceRawType::i16;
  const double low = narrow ? std::numeric_limits<std::int16_t>::min() : std::numeric_limits<std::int32_t>::min();
  const double high = narrow ? std::numeric_limits<std::int16_t>::max() : std::numeric_limits<std::int32_t>::max();
  if (std::isnan(raw)) {
    raw_[axis] = 0;
    ++counters_.saturated;
  } else if (raw < low || raw > high) {
    raw_[axis] = static_cast<std::int32_t>(raw < low ? low : high);
    ++counters_.saturated;
  } else {
    raw_[axis] = static_cast<std::int32_t>(raw);
  }
}

void ForceSensorNode::send_tpdos() noexcept {
  if (!powered_ || nmt_ != NmtState::operational) return;
  std::size_t axis = 0;
  for (std::size_t frame = 0; frame < frame_count_; ++frame) {
    std::array<std::int64_t, drivers::canopen::PdoMapping::kMaxEntries> values{};
    for (std::size_t k = 0; k < tpdos_[frame].count; ++k) values[k] = raw_[axis++];
    send(drivers::canopen::encode_pdo(tpdos_[frame], values));
    ++counters_.tpdos_sent;
  }
}

}  // namespace teleop::sim
