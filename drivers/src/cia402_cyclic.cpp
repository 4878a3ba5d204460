#include <array>

#include "teleop/drivers/cia402/cyclic.hpp"

namespace teleop::drivers::cia402 {
namespace {

canopen::PdoMapping two_entry_mapping(std::uint16_t cob_id, canopen::PdoEntry first,
                                      canopen::PdoEntry second) noexcept {
  canopen::PdoMapping mapping;
  mapping.cob_id = cob_id;
  mapping.entries[0] = first;
  mapping.entries[1] = second;
  mapping.count = 2;
  return mapping;
}

std::uint16_t per_node(std::uint16_t base, canopen::NodeId node) noexcept {
  return static_cast<std::uint16_t>(base + node);
}

}  // namespace

canopen::PdoMapping default_tpdo1(canopen::NodeId node, const canopen::CobIds& ids) noexcept {
  return two_entry_mapping(per_node(ids.tpdo_base[0], node), {object::statusword, 0, 16, false},
                           {object::position_actual, 0, 32, true});
}

canopen::PdoMapping default_tpdo2(canopen::NodeId node, const canopen::CobIds& ids) noexcept {
  return two_entry_mapping(per_node(ids.tpdo_base[1], node), {object::velocity_actual, 0, 32, true},
                           {object::torque_actual, 0, 16, true});
}

canopen::PdoMapping default_tpdo3(canopen::NodeId node, const canopen::CobIds& ids) noexcept {
  canopen::PdoMapping mapping;
  mapping.cob_id = per_node(ids.tpdo_base[2], node);
  mapping.entries[0] = {object::digital_inputs, 0, 32, false};
  mapping.count = 1;
  return mapping;
}

canopen::PdoMapping default_rpdo1(canopen::NodeId node, const canopen::CobIds& ids) noexcept {
  return two_entry_mapping(per_node(ids.rpdo_base[0], node), {object::controlword, 0, 16, false},
                           {object::target_torque, 0, 16, true});
}

DrivePdo::DrivePdo(canopen::NodeId node, const canopen::CobIds& ids) noexcept
    : tpdo1_(default_tpdo1(node, ids)),
      tpdo2_(default_tpdo2(node, ids)),
      tpdo3_(default_tpdo3(node, ids)),
      rpdo1_(default_rpdo1(node, ids)) {}

void DrivePdo::begin_cycle() noexcept {
  feedback_.status_fresh = false;
  feedback_.motion_fresh = false;
  feedback_.inputs_fresh = false;
}

PdoFeed DrivePdo::on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept {
  if (frame.extended || (frame.id != tpdo1_.cob_id && frame.id != tpdo2_.cob_id && frame.id != tpdo3_.cob_id)) {
    return PdoFeed::not_for_us;
  }
  std::array<std::int64_t, 2> values{};
  if (frame.id == tpdo1_.cob_id && canopen::decode_pdo(tpdo1_, frame, values)) {
    if (feedback_.status_fresh) ++counters_.duplicates;
    ++counters_.status_frames;
    feedback_.statusword = static_cast<std::uint16_t>(values[0]);
    feedback_.position_counts = static_cast<std::int32_t>(values[1]);
    feedback_.status_fresh = true;
    feedback_.status_ns = now_ns;
    feedback_.ever_received = true;
    return PdoFeed::status;
  }
  if (frame.id == tpdo2_.cob_id && canopen::decode_pdo(tpdo2_, frame, values)) {
    if (feedback_.motion_fresh) ++counters_.duplicates;
    ++counters_.motion_frames;
    feedback_.velocity = static_cast<std::int32_t>(values[0]);
    feedback_.torque_per_mille = static_cast<std::int16_t>(values[1]);
    feedback_.motion_fresh = true;
    feedback_.motion_ns = now_ns;
    return PdoFeed::motion;
  }
  if (frame.id == tpdo3_.cob_id && canopen::decode_pdo(tpdo3_, frame, values)) {
    if (feedback_.inputs_fresh) ++counters_.duplicates;
    ++counters_.input_frames;
    feedback_.digital_inputs = static_cast<std::uint32_t>(values[0]);
    feedback_.inputs_fresh = true;
    feedback_.inputs_ns = now_ns;
    return PdoFeed::inputs;
  }
  ++counters_.malformed;
  return PdoFeed::malformed;
}

CanFrame DrivePdo::command_frame(std::uint16_t controlword,
                                 std::int16_t target_torque_per_mille) const noexcept {
  const std::array<std::int64_t, 2> values{controlword, target_torque_per_mille};
  return canopen::encode_pdo(rpdo1_, values);
}

}  // namespace teleop::drivers::cia402
