// The emulated drive's SDO server and object values: expedited and segmented transfers over the
// table of object_dictionary.hpp, and what each object reads and accepts. Part of DriveNode (its
// other half is drive_node.cpp), split off so that neither file is a long one.
#include <algorithm>
#include <cstring>

#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/drivers/cia402/cyclic.hpp"
#include "teleop/sim/drive_node.hpp"

namespace teleop::sim {
namespace {

using drivers::CanFrame;
using drivers::canopen::DataType;
using drivers::canopen::NmtState;
using drivers::canopen::SdoKind;
using drivers::canopen::SdoMessage;
using drivers::cia402::DriveState;
namespace abort_code = drivers::canopen::sdo_abort;
namespace object = drivers::canopen::object;

// Which PDO a communication (0x14xx/0x18xx) or mapping (0x16xx/0x1Axx) object belongs to.
constexpr int kNoPdo = -1;
int pdo_slot_of(std::uint16_t index, bool& is_mapping) noexcept {
  is_mapping = false;
  switch (index) {
    case object::rpdo_communication_of(1): return 0;
    case object::tpdo_communication_of(1): return 1;
    case object::tpdo_communication_of(2): return 2;
    case object::tpdo_communication_of(3): return 3;
    case object::rpdo_mapping_of(1): is_mapping = true; return 0;
    case object::tpdo_mapping_of(1): is_mapping = true; return 1;
    case object::tpdo_mapping_of(2): is_mapping = true; return 2;
    case object::tpdo_mapping_of(3): is_mapping = true; return 3;
    default: return kNoPdo;
  }
}

std::size_t copy_text(const std::string& text, std::span<std::uint8_t> out) noexcept {
  const std::size_t n = std::min(text.size(), out.size());
  std::memcpy(out.data(), text.data(), n);
  return n;
}

// The value of little-endian bytes as the entry's type: sign-extended for a signed type.
std::int64_t numeric_value(const OdEntry& entry, std::span<const std::uint8_t> bytes) noexcept {
  std::uint64_t raw = 0;
  for (std::size_t i = 0; i < bytes.size() && i < 8; ++i) raw |= std::uint64_t{bytes[i]} << (8U * i);
  if (drivers::canopen::data_type_is_signed(entry.type) && !bytes.empty() && bytes.size() < 8) {
    const std::uint64_t sign = std::uint64_t{1} << (8U * bytes.size() - 1U);
    raw = (raw ^ sign) - sign;
  }
  return static_cast<std::int64_t>(raw);
}

}  // namespace

// ---- SDO server ---------------------------------------------------------------------------------

FrameFeed DriveNode::on_sdo_frame(const CanFrame& frame, std::int64_t now_ns) noexcept {
  const auto decoded = drivers::canopen::decode_sdo(frame, options_.cob_ids);
  if (nmt_ != NmtState::pre_operational && nmt_ != NmtState::operational) {
    return decoded ? FrameFeed::unexpected : FrameFeed::malformed;  // SDO is off in stopped
  }
  if (!decoded) {
    // An 8-byte request with a command specifier we do not serve (block, garbage): CiA 301
    // answers with an abort so that the client does not wait for its timeout.
    if (frame.size == 8 && !frame.remote && !frame.fd) {
      const auto index = static_cast<std::uint16_t>(frame.data[1] | (frame.data[2] << 8U));
      transfer_.kind = SdoTransfer::Kind::none;
      send_sdo_abort(index, frame.data[3], abort_code::bad_command);
    }
    return FrameFeed::malformed;
  }
  const SdoMessage& request = decoded->message;
  if (request.kind == SdoKind::abort) {
    transfer_.kind = SdoTransfer::Kind::none;  // the client gave up: so do we
    return FrameFeed::handled;
  }
  ++counters_.sdo_requests;
  answer_sdo(request, now_ns);
  return FrameFeed::handled;
}

void DriveNode::answer_sdo(const SdoMessage& request, std::int64_t now_ns) noexcept {
  if (request.kind == SdoKind::download_segment || request.kind == SdoKind::upload_segment_request) {
    on_sdo_segment(request, now_ns);
    return;
  }
  transfer_.kind = SdoTransfer::Kind::none;  // an initiate ends any transfer in progress
  if (faults_.silent_sdo_index != 0 && request.index == faults_.silent_sdo_index) return;
  if (faults_.abort_sdo_index != 0 && request.index == faults_.abort_sdo_index) {
    send_sdo_abort(request.index, request.subindex, faults_.abort_sdo_code);
    return;
  }
  if (std::find(faults_.missing_objects.begin(), faults_.missing_objects.end(), request.index) !=
      faults_.missing_objects.end()) {
    send_sdo_abort(request.index, request.subindex, abort_code::no_object);
    return;
  }
  const OdEntry* entry = find_od_entry(request.index, request.subindex);
  if (entry == nullptr) {
    send_sdo_abort(request.index, request.subindex,
                   od_object_exists(request.index) ? abort_code::no_subindex : abort_code::no_object);
    return;
  }
  if (request.kind == SdoKind::upload_request) {
    if (!drivers::canopen::access_readable(entry->access)) {
      send_sdo_abort(request.index, request.subindex, abort_code::write_only);
      return;
    }
    const std::size_t n = read_value(*entry, transfer_.data);
    if (n <= 4 && n > 0) {
      std::uint32_t value = 0;
      for (std::size_t i = 0; i < n; ++i) value |= std::uint32_t{transfer_.data[i]} << (8U * i);
      const SdoMessage response{SdoKind::upload_response, options_.node, request.index, request.subindex,
                                value, static_cast<std::uint8_t>(n), 0};
      send(drivers::canopen::encode_sdo(response, false, options_.cob_ids));
      return;
    }
    // Longer (or empty: a string): segmented, the size indicated.
    transfer_.kind = SdoTransfer::Kind::upload;
    transfer_.entry = entry;
    transfer_.toggle = false;
    transfer_.length = static_cast<std::uint32_t>(n);
    transfer_.offset = 0;
    transfer_.last_ns = now_ns;
    const SdoMessage response{SdoKind::upload_initiate_response, options_.node, request.index,
                              request.subindex, transfer_.length, 4, 0};
    send(drivers::canopen::encode_sdo(response, false, options_.cob_ids));
    return;
  }
  // download_request (expedited) or download_initiate (segmented)
  if (!drivers::canopen::access_writable(entry->access)) {
    send_sdo_abort(request.index, request.subindex, abort_code::read_only);
    return;
  }
  const std::uint8_t type_size = drivers::canopen::data_type_size(entry->type);
  if (request.kind == SdoKind::download_request) {
    std::array<std::uint8_t, 4> bytes{};
    for (std::size_t i = 0; i < 4; ++i) bytes[i] = static_cast<std::uint8_t>(request.value >> (8U * i));
    const std::size_t n = request.size == 0 ? 4 : request.size;
    finish_download(*entry, std::span<const std::uint8_t>(bytes.data(), n), request.size != 0, nullptr, now_ns);
    return;
  }
  // Segmented: an indicated size is checked now, the data when the last segment is in.
  if (request.size != 0) {
    std::uint32_t code = 0;
    if (type_size != 0 && request.value > type_size) code = abort_code::length_too_high;
    if (type_size != 0 && request.value < type_size) code = abort_code::length_too_low;
    if (request.value > kMaxValueBytes) code = abort_code::length_too_high;
    if (code != 0) {
      send_sdo_abort(request.index, request.subindex, code);
      return;
    }
  }
  transfer_.kind = SdoTransfer::Kind::download;
  transfer_.entry = entry;
  transfer_.toggle = false;
  transfer_.length = request.size != 0 ? request.value : 0;
  transfer_.offset = 0;
  transfer_.last_ns = now_ns;
  const SdoMessage response{SdoKind::download_response, options_.node, request.index, request.subindex, 0, 0, 0};
  send(drivers::canopen::encode_sdo(response, false, options_.cob_ids));
}

void DriveNode::on_sdo_segment(const SdoMessage& request, std::int64_t now_ns) noexcept {
  const bool download = request.kind == SdoKind::download_segment;
  const SdoTransfer::Kind wanted = download ? SdoTransfer::Kind::download : SdoTransfer::Kind::upload;
  if (transfer_.kind != wanted) {
    // A segment without its transfer: the specifier is not valid now (CiA 301).
    const std::uint16_t index = transfer_.kind != SdoTransfer::Kind::none ? transfer_.entry->index : 0;
    const std::uint8_t sub = transfer_.kind != SdoTransfer::Kind::none ? transfer_.entry->subindex : 0;
    transfer_.kind = SdoTransfer::Kind::none;
    send_sdo_abort(index, sub, abort_code::bad_command);
    return;
  }
  const OdEntry& entry = *transfer_.entry;
  if (request.toggle != transfer_.toggle) {
    transfer_.kind = SdoTransfer::Kind::none;
    send_sdo_abort(entry.index, entry.subindex, abort_code::toggle_bit);
    return;
  }
  transfer_.last_ns = now_ns;
  if (download) {
    if (transfer_.offset + request.size > kMaxValueBytes ||
        (transfer_.length != 0 && transfer_.offset + request.size > transfer_.length)) {
      transfer_.kind = SdoTransfer::Kind::none;
      send_sdo_abort(entry.index, entry.subindex, abort_code::length_too_high);
      return;
    }
    std::copy_n(request.data.begin(), request.size, transfer_.data.begin() + transfer_.offset);
    transfer_.offset += request.size;
    if (!request.last) {
      SdoMessage ack{SdoKind::download_segment_response, options_.node};
      ack.toggle = transfer_.toggle;
      transfer_.toggle = !transfer_.toggle;
      send(drivers::canopen::encode_sdo(ack, false, options_.cob_ids));
      return;
    }
    transfer_.kind = SdoTransfer::Kind::none;
    if (transfer_.length != 0 && transfer_.offset != transfer_.length) {
      send_sdo_abort(entry.index, entry.subindex, abort_code::length_mismatch);
      return;
    }
    finish_download(entry, std::span<const std::uint8_t>(transfer_.data.data(), transfer_.offset), true, &request,
                    now_ns);
    return;
  }
  SdoMessage segment{SdoKind::upload_segment, options_.node};
  const std::uint32_t left = transfer_.length - transfer_.offset;
  segment.size = static_cast<std::uint8_t>(std::min<std::uint32_t>(left, 7));
  std::copy_n(transfer_.data.begin() + transfer_.offset, segment.size, segment.data.begin());
  transfer_.offset += segment.size;
  segment.toggle = transfer_.toggle;
  segment.last = transfer_.offset >= transfer_.length;
  transfer_.toggle = !transfer_.toggle;
  if (segment.last) transfer_.kind = SdoTransfer::Kind::none;
  send(drivers::canopen::encode_sdo(segment, false, options_.cob_ids));
}

void DriveNode::finish_download(const OdEntry& entry, std::span<const std::uint8_t> bytes, bool size_indicated,
                                const SdoMessage* last_segment, std::int64_t now_ns) noexcept {
  const std::uint8_t type_size = drivers::canopen::data_type_size(entry.type);
  std::uint32_t code = 0;
  if (entry.type == DataType::visible_string) {
    // The one writable string (kUserLabelIndex): taken as sent, at most kMaxValueBytes (checked
    // as the segments came in).
    label_size_ = std::min(bytes.size(), label_.size());
    std::copy_n(bytes.begin(), label_size_, label_.begin());
  } else if (type_size == 0) {
    code = abort_code::unsupported_access;  // no other writable string or domain
  } else if (!size_indicated) {
    // Size not indicated: four bytes are taken, which only fits a 4-byte object.
    if (type_size != 4) code = abort_code::length_mismatch;
  } else if (bytes.size() > type_size) {
    code = abort_code::length_too_high;
  } else if (bytes.size() < type_size) {
    code = abort_code::length_too_low;
  }
  if (code == 0 && type_size != 0) {
    const std::int64_t value = numeric_value(entry, bytes.first(std::min<std::size_t>(bytes.size(), type_size)));
    if (value < od_low(entry)) code = abort_code::value_too_low;
    if (value > od_high(entry)) code = abort_code::value_too_high;
    const bool keeps = faults_.keeps_sdo_index != 0 && entry.index == faults_.keeps_sdo_index;
    const auto written = keeps ? faults_.keeps_sdo_value : static_cast<std::uint32_t>(value);
    if (code == 0) code = write_object(entry.index, entry.subindex, written, now_ns);
  }
  if (code != 0) {
    send_sdo_abort(entry.index, entry.subindex, code);
    return;
  }
  SdoMessage response{SdoKind::download_response, options_.node, entry.index, entry.subindex, 0, 0, 0};
  if (last_segment != nullptr) {
    // The end of a segmented download: the last segment's response, with its toggle.
    response = SdoMessage{SdoKind::download_segment_response, options_.node};
    response.toggle = last_segment->toggle;
  }
  send(drivers::canopen::encode_sdo(response, false, options_.cob_ids));
}

// ---- object values ------------------------------------------------------------------------------

std::uint32_t DriveNode::supported_modes() const noexcept {
  // 0x6502: only CST (bit 9); the no_cst quirk offers CSP and CSV (bits 7, 8) instead.
  return options_.quirks.no_cst ? (1U << 7U) | (1U << 8U) : kModeBitCst;
}

std::size_t DriveNode::read_value(const OdEntry& entry, std::span<std::uint8_t> out) const noexcept {
  switch (entry.index) {
    case object::device_name: return copy_text(options_.device_name, out);
    case object::hardware_version: return copy_text(options_.hardware_version, out);
    case object::software_version: return copy_text(options_.software_version, out);
    case kUserLabelIndex: {
      const std::size_t n = std::min(label_size_, out.size());
      std::copy_n(label_.begin(), n, out.begin());
      return n;
    }
    default: break;
  }
  const std::size_t n = std::min<std::size_t>(drivers::canopen::data_type_size(entry.type), out.size());
  const std::uint32_t value = read_object(entry.index, entry.subindex);
  for (std::size_t i = 0; i < n; ++i) out[i] = i < 4 ? static_cast<std::uint8_t>(value >> (8U * i)) : std::uint8_t{0};
  return n;
}

std::uint32_t DriveNode::read_object(std::uint16_t index, std::uint8_t subindex) const noexcept {
  bool is_mapping = false;
  const int slot = pdo_slot_of(index, is_mapping);
  if (slot != kNoPdo) {
    const PdoObjects& pdo = pdos_[static_cast<std::size_t>(slot)];
    if (is_mapping) return subindex == 0 ? pdo.count : pdo.entries[subindex - 1U];
    switch (subindex) {
      case 0: return slot == kRpdo1 ? 5U : 2U;  // highest sub-index (RPDO1 has its event timer)
      case 1: return pdo.cob_id;
      case 5: return pdo.event_timer_ms;
      default: return pdo.transmission_type;
    }
  }
  switch (index) {
    case object::device_type: return options_.device_type;
    case object::error_register: return error_register_;
    case object::consumer_heartbeat_time: return subindex == 0 ? 1U : consumer_;
    case object::producer_heartbeat_time: return heartbeat_ms_;
    case object::identity:
      switch (subindex) {
        case 0: return 4U;
        case 1: return options_.identity.vendor;
        case 2: return options_.identity.product;
        case 3: return options_.identity.revision;
        default: return options_.identity.serial.value_or(options_.node);
      }
    case object::error_code: return error_code_;
    case object::max_torque: return max_torque_;
    case object::supported_drive_modes: return supported_modes();
    case object::controlword: return controlword_;
    case object::statusword: return statusword();
    case object::modes_of_operation:
    case object::modes_of_operation_display: return static_cast<std::uint8_t>(mode_);
    case object::position_actual: return static_cast<std::uint32_t>(position_counts_);
    case object::velocity_actual: return static_cast<std::uint32_t>(velocity_);
    case object::target_torque: return static_cast<std::uint16_t>(target_torque_);
    case object::rated_torque: return rated_torque_mnm_;
    case object::torque_actual: return static_cast<std::uint16_t>(applied_torque_per_mille());
    case object::digital_inputs: return digital_inputs_;
    default: return 0;
  }
}

std::uint32_t DriveNode::write_object(std::uint16_t index, std::uint8_t subindex, std::uint32_t value,
                                      std::int64_t now_ns) noexcept {
  bool is_mapping = false;
  if (pdo_slot_of(index, is_mapping) != kNoPdo) return write_pdo_object(index, subindex, value);
  switch (index) {
    case object::consumer_heartbeat_time: {
      const std::uint32_t node = (value >> 16U) & 0xFFU;
      if ((value & 0xFF00'0000U) != 0 || node > 127) return abort_code::value_range;
      consumer_ = value;
      consumer_armed_ = false;  // CiA 301: monitoring starts with the next heartbeat
      return 0;
    }
    case object::producer_heartbeat_time:
      heartbeat_ms_ = static_cast<std::uint16_t>(value);
      next_heartbeat_ns_ = now_ns;  // first heartbeat at the next poll
      return 0;
    case object::controlword:
      apply_controlword(static_cast<std::uint16_t>(value), now_ns);
      return 0;
    case object::modes_of_operation: {
      const auto mode = static_cast<std::int8_t>(static_cast<std::uint8_t>(value));
      const bool cst = mode == drivers::cia402::kModeCyclicSynchronousTorque && !options_.quirks.no_cst;
      if (mode != 0 && !cst) return abort_code::value_range;
      if (power_ == DriveState::operation_enabled && mode != mode_) return abort_code::device_state;
      mode_ = mode;
      return 0;
    }
    case object::target_torque:
      target_torque_ = static_cast<std::int16_t>(static_cast<std::uint16_t>(value));
      return 0;
    case object::rated_torque:
      rated_torque_mnm_ = value;  // the table's low limit keeps it > 0
      return 0;
    case object::max_torque:
      max_torque_ = static_cast<std::uint16_t>(value);
      return 0;
    case kInjectFaultIndex:
      inject_fault(static_cast<std::uint16_t>(value), now_ns);
      return 0;
    default: return abort_code::unsupported_access;  // not reached: the table says read-only
  }
}

std::uint32_t DriveNode::write_pdo_object(std::uint16_t index, std::uint8_t subindex, std::uint32_t value) noexcept {
  bool is_mapping = false;
  const auto slot = static_cast<std::size_t>(pdo_slot_of(index, is_mapping));
  PdoObjects& pdo = pdos_[slot];
  const PdoObjects& default_pdo = default_pdos_[slot];
  if (!is_mapping) {
    if (subindex == 1) {
      // Only the default COB-ID is supported; bit 31 switches the PDO off and on.
      if ((value & ~kPdoDisabled) != default_pdo.cob_id) return abort_code::value_range;
      pdo.cob_id = value;
      return 0;
    }
    if (subindex == 5) {
      // RPDO1's event timer, ms (UNSIGNED16, any value; 0 = off). Monitoring starts with the next
      // RPDO1, not at once (CiA 301).
      pdo.event_timer_ms = static_cast<std::uint16_t>(value);
      rpdo_deadline_armed_ = false;
      return 0;
    }
    if (value != 1) return abort_code::value_range;  // transmission type: synchronous, every SYNC
    pdo.transmission_type = 1;
    return 0;
  }
  // CiA 301: the mapping changes only while the PDO is disabled, entries only while the count is 0.
  if ((pdo.cob_id & kPdoDisabled) == 0) return abort_code::device_state;
  if (subindex == 0) {
    if (value != 0 && value != default_pdo.count) return abort_code::value_range;
    pdo.count = static_cast<std::uint8_t>(value);
    return 0;
  }
  if (pdo.count != 0) return abort_code::device_state;
  if (value != default_pdo.entries[subindex - 1U]) return abort_code::not_mappable;
  pdo.entries[subindex - 1U] = value;
  return 0;
}


}  // namespace teleop::sim
