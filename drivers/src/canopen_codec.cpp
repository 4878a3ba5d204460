// CANopen (CiA 301) frame codecs. Every decoder first checks that the frame is a plain classic data
// frame (no extended id, no RTR, no error flag, no FD) and has exactly the size its kind requires,
// so no decoder ever reads past `size` bytes or past the classic 8-byte payload.
// One file above 500 lines on purpose: every CiA 301 object's encoder and decoder side by side,
// so that a frame's layout is described in one place (codec.hpp's rule).
#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers::canopen {
namespace {

constexpr std::uint8_t kMaxNodeId = 127;

// A frame with an 11-bit id and `size` zeroed data bytes.
CanFrame make_frame(std::uint32_t id, std::uint8_t size) noexcept {
  CanFrame frame;
  frame.id = id & 0x7FFU;
  frame.size = size;
  return frame;
}

bool is_plain_data_frame(const CanFrame& frame) noexcept {
  return !frame.extended && !frame.remote && !frame.error && !frame.fd &&
         frame.size <= CanFrame::kClassicMaxData;
}

// Node id carried by a per-node COB-ID (base + node), or 0 when the id is outside base+1..base+127.
NodeId node_from_cob_id(std::uint32_t id, std::uint16_t base) noexcept {
  if (id <= base || id > static_cast<std::uint32_t>(base) + kMaxNodeId) return 0;
  return static_cast<NodeId>(id - base);
}

void put_u16(std::uint8_t* out, std::uint16_t value) noexcept {
  out[0] = static_cast<std::uint8_t>(value & 0xFFU);
  out[1] = static_cast<std::uint8_t>(value >> 8U);
}

void put_u32(std::uint8_t* out, std::uint32_t value) noexcept {
  for (int i = 0; i < 4; ++i) out[i] = static_cast<std::uint8_t>((value >> (8 * i)) & 0xFFU);
}

std::uint16_t get_u16(const std::uint8_t* in) noexcept {
  return static_cast<std::uint16_t>(in[0] | (in[1] << 8U));
}

std::uint32_t get_u32(const std::uint8_t* in) noexcept {
  return static_cast<std::uint32_t>(in[0]) | (static_cast<std::uint32_t>(in[1]) << 8U) |
         (static_cast<std::uint32_t>(in[2]) << 16U) | (static_cast<std::uint32_t>(in[3]) << 24U);
}

// Keeps the low `size` bytes of an expedited value (size 0 = not indicated: all four bytes).
std::uint32_t truncate_to_size(std::uint32_t value, std::uint8_t size) noexcept {
  if (size == 0 || size >= 4) return value;
  return value & ((1U << (8U * size)) - 1U);
}

bool is_known_nmt_command(std::uint8_t byte) noexcept {
  switch (static_cast<NmtCommand>(byte)) {
    case NmtCommand::start:
    case NmtCommand::stop:
    case NmtCommand::enter_pre_operational:
    case NmtCommand::reset_node:
    case NmtCommand::reset_communication:
      return true;
  }
  return false;
}

bool is_known_nmt_state(std::uint8_t byte) noexcept {
  switch (static_cast<NmtState>(byte)) {
    case NmtState::boot_up:
    case NmtState::stopped:
    case NmtState::operational:
    case NmtState::pre_operational:
      return true;
  }
  return false;
}

// CiA 301 SDO command byte layouts: the command specifier in bits 7..5.
constexpr std::uint8_t kCcsDownloadSegment = 0;   // client: download segment
constexpr std::uint8_t kCcsDownloadInitiate = 1;  // client: download initiate request
constexpr std::uint8_t kCcsUploadInitiate = 2;    // client: upload initiate request
constexpr std::uint8_t kCcsUploadSegment = 3;     // client: upload segment request
constexpr std::uint8_t kScsUploadSegment = 0;     // server: upload segment
constexpr std::uint8_t kScsDownloadSegment = 1;   // server: download segment response
constexpr std::uint8_t kScsUploadInitiate = 2;    // server: upload initiate response
constexpr std::uint8_t kScsDownloadInitiate = 3;  // server: download initiate response
constexpr std::uint8_t kCsAbort = 4;              // either: abort transfer (0x80)
constexpr std::uint8_t kBitExpedited = 0x02;
constexpr std::uint8_t kBitSizeIndicated = 0x01;
constexpr std::uint8_t kBitToggle = 0x10;
constexpr std::uint8_t kBitLastSegment = 0x01;

// Segment command byte: cs, toggle (bit 4), n = bytes without data (bits 3..1), c (bit 0).
std::uint8_t segment_command(std::uint8_t cs, const SdoMessage& msg) noexcept {
  const std::uint8_t size = msg.size > 7 ? 7 : msg.size;
  return static_cast<std::uint8_t>((cs << 5U) | (msg.toggle ? kBitToggle : 0U) | ((7U - size) << 1U) |
                                   (msg.last ? kBitLastSegment : 0U));
}

void put_segment(CanFrame& frame, const SdoMessage& msg) noexcept {
  const std::uint8_t size = msg.size > 7 ? 7 : msg.size;
  for (std::size_t i = 0; i < size; ++i) frame.data[1 + i] = msg.data[i];
}

void get_segment(const CanFrame& frame, SdoMessage& msg) noexcept {
  const std::uint8_t command = frame.data[0];
  msg.toggle = (command & kBitToggle) != 0;
  msg.last = (command & kBitLastSegment) != 0;
  msg.size = static_cast<std::uint8_t>(7U - ((command >> 1U) & 0x07U));
  for (std::size_t i = 0; i < msg.size; ++i) msg.data[i] = frame.data[1 + i];
}

// Initiate of a segmented transfer (e = 0): n must be 0, reserved bit 4 clear.
bool parse_segmented_initiate(std::uint8_t command, const std::uint8_t* payload, SdoMessage& msg) noexcept {
  if ((command & 0x1EU) != 0) return false;
  const bool indicated = (command & kBitSizeIndicated) != 0;
  msg.size = indicated ? 4 : 0;
  msg.value = indicated ? get_u32(payload) : 0;
  return true;
}

// Command byte of an expedited initiate carrying data: cs in bits 7..5, n (bytes that do NOT carry
// data) in bits 3..2, e and s in bits 1..0.
std::uint8_t expedited_command(std::uint8_t cs, std::uint8_t size) noexcept {
  std::uint8_t command = static_cast<std::uint8_t>((cs << 5U) | kBitExpedited);
  if (size >= 1 && size <= 4) {
    command = static_cast<std::uint8_t>(command | ((4U - size) << 2U) | kBitSizeIndicated);
  }
  return command;
}

// Parses the size of an expedited initiate with data; false for segmented transfers (e = 0),
// reserved bit 4 set, or n set without s.
bool parse_expedited_size(std::uint8_t command, std::uint8_t& size) noexcept {
  if ((command & 0x10U) != 0 || (command & kBitExpedited) == 0) return false;
  const auto unused = static_cast<std::uint8_t>((command >> 2U) & 0x03U);
  if ((command & kBitSizeIndicated) != 0) {
    size = static_cast<std::uint8_t>(4U - unused);
    return true;
  }
  size = 0;
  return unused == 0;
}

}  // namespace

// ---- NMT -------------------------------------------------------------------------------------

CanFrame encode_nmt(const NmtMessage& msg, const CobIds& ids) noexcept {
  CanFrame frame = make_frame(ids.nmt, 2);
  frame.data[0] = static_cast<std::uint8_t>(msg.command);
  frame.data[1] = msg.node;
  return frame;
}

std::optional<NmtMessage> decode_nmt(const CanFrame& frame, const CobIds& ids) noexcept {
  if (!is_plain_data_frame(frame) || frame.id != ids.nmt || frame.size != 2) return std::nullopt;
  if (!is_known_nmt_command(frame.data[0]) || frame.data[1] > kMaxNodeId) return std::nullopt;
  return NmtMessage{static_cast<NmtCommand>(frame.data[0]), frame.data[1]};
}

// ---- SYNC ------------------------------------------------------------------------------------

CanFrame encode_sync(const CobIds& ids) noexcept { return make_frame(ids.sync, 0); }

bool is_sync(const CanFrame& frame, const CobIds& ids) noexcept {
  // DLC 1 is a SYNC with the optional counter (CiA 301 object 0x1019); the counter is not used.
  return is_plain_data_frame(frame) && frame.id == ids.sync && frame.size <= 1;
}

// ---- Heartbeat -------------------------------------------------------------------------------

CanFrame encode_heartbeat(const Heartbeat& hb, const CobIds& ids) noexcept {
  CanFrame frame = make_frame(static_cast<std::uint32_t>(ids.heartbeat_base) + hb.node, 1);
  frame.data[0] = static_cast<std::uint8_t>(hb.state);
  return frame;
}

std::optional<Heartbeat> decode_heartbeat(const CanFrame& frame, const CobIds& ids) noexcept {
  if (!is_plain_data_frame(frame) || frame.size != 1) return std::nullopt;
  const NodeId node = node_from_cob_id(frame.id, ids.heartbeat_base);
  if (node == 0 || !is_known_nmt_state(frame.data[0])) return std::nullopt;
  return Heartbeat{node, static_cast<NmtState>(frame.data[0])};
}

// ---- SDO -------------------------------------------------------------------------------------

CanFrame encode_sdo(const SdoMessage& msg, bool to_server, const CobIds& ids) noexcept {
  const std::uint16_t base = to_server ? ids.sdo_request_base : ids.sdo_response_base;
  CanFrame frame = make_frame(static_cast<std::uint32_t>(base) + msg.node, 8);
  const std::uint8_t size = msg.size > 4 ? 4 : msg.size;
  const auto initiate_segmented = [&](std::uint8_t cs) {
    frame.data[0] = static_cast<std::uint8_t>((cs << 5U) | (msg.size != 0 ? kBitSizeIndicated : 0U));
    if (msg.size != 0) put_u32(&frame.data[4], msg.value);
  };
  switch (msg.kind) {
    case SdoKind::download_request:
      frame.data[0] = expedited_command(kCcsDownloadInitiate, size);
      put_u32(&frame.data[4], truncate_to_size(msg.value, size));
      break;
    case SdoKind::download_response:
      frame.data[0] = static_cast<std::uint8_t>(kScsDownloadInitiate << 5U);
      break;
    case SdoKind::upload_request:
      frame.data[0] = static_cast<std::uint8_t>(kCcsUploadInitiate << 5U);
      break;
    case SdoKind::upload_response:
      frame.data[0] = expedited_command(kScsUploadInitiate, size);
      put_u32(&frame.data[4], truncate_to_size(msg.value, size));
      break;
    case SdoKind::abort:
      frame.data[0] = static_cast<std::uint8_t>(kCsAbort << 5U);
      put_u32(&frame.data[4], msg.abort_code);
      break;
    case SdoKind::download_initiate:
      initiate_segmented(kCcsDownloadInitiate);
      break;
    case SdoKind::upload_initiate_response:
      initiate_segmented(kScsUploadInitiate);
      break;
    case SdoKind::download_segment:
    case SdoKind::upload_segment:
      // Segments carry no index: bytes 1..7 are data (unused ones zero).
      frame.data[0] = segment_command(msg.kind == SdoKind::download_segment ? kCcsDownloadSegment : kScsUploadSegment, msg);
      put_segment(frame, msg);
      return frame;
    case SdoKind::download_segment_response:
    case SdoKind::upload_segment_request: {
      const std::uint8_t cs = msg.kind == SdoKind::download_segment_response ? kScsDownloadSegment : kCcsUploadSegment;
      frame.data[0] = static_cast<std::uint8_t>((cs << 5U) | (msg.toggle ? kBitToggle : 0U));
      return frame;  // bytes 1..7 reserved (zero)
    }
  }
  put_u16(&frame.data[1], msg.index);
  frame.data[3] = msg.subindex;
  return frame;
}

std::optional<DecodedSdo> decode_sdo(const CanFrame& frame, const CobIds& ids) noexcept {
  if (!is_plain_data_frame(frame) || frame.size != 8) return std::nullopt;
  bool to_server = true;
  NodeId node = node_from_cob_id(frame.id, ids.sdo_request_base);
  if (node == 0) {
    to_server = false;
    node = node_from_cob_id(frame.id, ids.sdo_response_base);
  }
  if (node == 0) return std::nullopt;

  SdoMessage msg{};
  msg.node = node;
  const std::uint8_t command = frame.data[0];
  const auto cs = static_cast<std::uint8_t>(command >> 5U);
  // Segments first: they carry data where the others carry index:sub.
  if (to_server && cs == kCcsDownloadSegment) {
    msg.kind = SdoKind::download_segment;
    get_segment(frame, msg);
    return DecodedSdo{msg, to_server};
  }
  if (!to_server && cs == kScsUploadSegment) {
    msg.kind = SdoKind::upload_segment;
    get_segment(frame, msg);
    return DecodedSdo{msg, to_server};
  }
  if ((to_server && cs == kCcsUploadSegment) || (!to_server && cs == kScsDownloadSegment)) {
    if ((command & 0x0FU) != 0) return std::nullopt;
    msg.kind = to_server ? SdoKind::upload_segment_request : SdoKind::download_segment_response;
    msg.toggle = (command & kBitToggle) != 0;
    return DecodedSdo{msg, to_server};
  }

  msg.index = get_u16(&frame.data[1]);
  msg.subindex = frame.data[3];
  const std::uint32_t payload = get_u32(&frame.data[4]);

  if (command == (kCsAbort << 5U)) {
    msg.kind = SdoKind::abort;
    msg.abort_code = payload;
    return DecodedSdo{msg, to_server};
  }
  if (to_server && cs == kCcsDownloadInitiate) {
    if ((command & kBitExpedited) == 0) {
      if (!parse_segmented_initiate(command, &frame.data[4], msg)) return std::nullopt;
      msg.kind = SdoKind::download_initiate;
      return DecodedSdo{msg, to_server};
    }
    if (!parse_expedited_size(command, msg.size)) return std::nullopt;
    msg.kind = SdoKind::download_request;
  } else if (to_server && command == (kCcsUploadInitiate << 5U)) {
    msg.kind = SdoKind::upload_request;
    return DecodedSdo{msg, to_server};
  } else if (!to_server && command == (kScsDownloadInitiate << 5U)) {
    msg.kind = SdoKind::download_response;
    return DecodedSdo{msg, to_server};
  } else if (!to_server && cs == kScsUploadInitiate) {
    if ((command & kBitExpedited) == 0) {
      if (!parse_segmented_initiate(command, &frame.data[4], msg)) return std::nullopt;
      msg.kind = SdoKind::upload_initiate_response;
      return DecodedSdo{msg, to_server};
    }
    if (!parse_expedited_size(command, msg.size)) return std::nullopt;
    msg.kind = SdoKind::upload_response;
  } else {
    return std::nullopt;
  }
  msg.value = truncate_to_size(payload, msg.size);
  return DecodedSdo{msg, to_server};
}

std::string_view sdo_abort_text(std::uint32_t abort_code) noexcept {
  switch (abort_code) {
    case 0x05030000:
      return "toggle bit not alternated";
    case 0x05040000:
      return "SDO protocol timed out";
    case 0x05040001:
      return "client/server command specifier not valid or unknown";
    case 0x05040002:
      return "invalid block size";
    case 0x05040003:
      return "invalid sequence number";
    case 0x05040004:
      return "CRC error";
    case 0x05040005:
      return "out of memory";
    case 0x06010000:
      return "unsupported access to an object";
    case 0x06010001:
      return "attempt to read a write only object";
    case 0x06010002:
      return "attempt to write a read only object";
    case 0x06020000:
      return "object does not exist in the object dictionary";
    case 0x06040041:
      return "object cannot be mapped to the PDO";
    case 0x06040042:
      return "the number and length of the objects to be mapped would exceed PDO length";
    case 0x06040043:
      return "general parameter incompatibility";
    case 0x06040047:
      return "general internal incompatibility in the device";
    case 0x06060000:
      return "access failed due to a hardware error";
    case 0x06070010:
      return "data type does not match, length of service parameter does not match";
    case 0x06070012:
      return "data type does not match, length of service parameter too high";
    case 0x06070013:
      return "data type does not match, length of service parameter too low";
    case 0x06090011:
      return "sub-index does not exist";
    case 0x06090030:
      return "value range of parameter exceeded";
    case 0x06090031:
      return "value of parameter written too high";
    case 0x06090032:
      return "value of parameter written too low";
    case 0x06090036:
      return "maximum value is less than minimum value";
    case 0x060A0023:
      return "resource not available: SDO connection";
    case 0x08000000:
      return "general error";
    case 0x08000020:
      return "data cannot be transferred or stored to the application";
    case 0x08000021:
      return "data cannot be transferred or stored to the application because of local control";
    case 0x08000022:
      return "data cannot be transferred or stored to the application because of the present "
             "device state";
    case 0x08000023:
      return "object dictionary dynamic generation failed or no object dictionary";
    case 0x08000024:
      return "no data available";
    default:
      return "unknown abort code";
  }
}

// ---- EMCY ------------------------------------------------------------------------------------

CanFrame encode_emcy(const Emcy& emcy, const CobIds& ids) noexcept {
  CanFrame frame = make_frame(static_cast<std::uint32_t>(ids.emcy_base) + emcy.node, 8);
  put_u16(&frame.data[0], emcy.error_code);
  frame.data[2] = emcy.error_register;
  for (std::size_t i = 0; i < emcy.vendor.size(); ++i) frame.data[3 + i] = emcy.vendor[i];
  return frame;
}

std::optional<Emcy> decode_emcy(const CanFrame& frame, const CobIds& ids) noexcept {
  if (!is_plain_data_frame(frame) || frame.size != 8) return std::nullopt;
  const NodeId node = node_from_cob_id(frame.id, ids.emcy_base);
  if (node == 0) return std::nullopt;  // base + 0 is SYNC with the default ids
  Emcy emcy{};
  emcy.node = node;
  emcy.error_code = get_u16(&frame.data[0]);
  emcy.error_register = frame.data[2];
  for (std::size_t i = 0; i < emcy.vendor.size(); ++i) emcy.vendor[i] = frame.data[3 + i];
  return emcy;
}

// canopen-codes: begin (EMCY error codes, not object indices: check_object_literals.py skips them)
std::string_view emcy_text(std::uint16_t error_code) noexcept {
  // Exact codes: CiA 301 communication errors and the CiA 402 drive codes seen in practice.
  switch (error_code) {
    case 0x0000:
      return "error reset or no error";
    case 0x1000:
      return "generic error";
    case 0x2110:
      return "short circuit/earth leakage (input)";
    case 0x2220:
      return "continuous over-current inside the device";
    case 0x2310:
      return "continuous over-current";
    case 0x2311:
      return "continuous over-current (device internal)";
    case 0x2320:
      return "short circuit/earth leakage (motor side)";
    case 0x3110:
      return "mains over-voltage";
    case 0x3120:
      return "mains under-voltage";
    case 0x3210:
      return "DC link over-voltage";
    case 0x3220:
      return "DC link under-voltage";
    case 0x4210:
      return "excess temperature device";
    case 0x4310:
      return "excess temperature drive";
    case 0x4410:
      return "excess temperature supply";
    case 0x5112:
      return "supply low voltage";
    case 0x5530:
      return "data storage (non-volatile memory) error";
    case 0x6100:
      return "internal software error";
    case 0x6200:
      return "user software error";
    case 0x6320:
      return "parameter error";
    case 0x7121:
      return "motor blocked";
    case 0x7305:
      return "incremental sensor 1 fault";
    case 0x8110:
      return "CAN overrun (objects lost)";
    case 0x8120:
      return "CAN in error passive mode";
    case 0x8130:
      return "life guard error or heartbeat error";
    case 0x8140:
      return "recovered from bus-off";
    case 0x8150:
      return "CAN-ID collision";
    case 0x8210:
      return "PDO not processed due to length error";
    case 0x8220:
      return "PDO length exceeded";
    case 0x8240:
      return "unexpected SYNC data length";
    case 0x8250:
      return "RPDO timeout";
    case 0x8611:
      return "following error";
    case 0x8612:
      return "reference limit";
    case 0xFF00:
      return "device specific";
    default:
      break;
  }
  // Sub-classes (high byte), then classes (high nibble), CiA 301 table 21.
  switch (error_code & 0xFF00U) {
    case 0x2100:
      return "current, device input side";
    case 0x2200:
      return "current inside the device";
    case 0x2300:
      return "current, device output side";
    case 0x3100:
      return "mains voltage";
    case 0x3200:
      return "voltage inside the device";
    case 0x3300:
      return "output voltage";
    case 0x4100:
      return "ambient temperature";
    case 0x4200:
      return "device temperature";
    case 0x6100:
      return "internal software";
    case 0x6200:
      return "user software";
    case 0x6300:
      return "data set";
    case 0x8100:
      return "communication";
    case 0x8200:
      return "protocol error";
    case 0xFF00:
      return "device specific";
    default:
      break;
  }
  switch (error_code & 0xF000U) {
    case 0x0000:
      return "error reset or no error";
    case 0x1000:
      return "generic error";
    case 0x2000:
      return "current";
    case 0x3000:
      return "voltage";
    case 0x4000:
      return "temperature";
    case 0x5000:
      return "device hardware";
    case 0x6000:
      return "device software";
    case 0x7000:
      return "additional modules";
    case 0x8000:
      return "monitoring";
    case 0x9000:
      return "external error";
    case 0xF000:
      return "additional functions";
    default:
      return "unknown error code";
  }
}
// canopen-codes: end

// ---- PDO -------------------------------------------------------------------------------------

std::size_t PdoMapping::byte_size() const noexcept {
  std::size_t bytes = 0;
  const std::size_t used = count < kMaxEntries ? count : kMaxEntries;
  for (std::size_t i = 0; i < used; ++i) bytes += entries[i].bits / 8U;
  return bytes;
}

namespace {
// Only whole-byte entries of 1, 2 or 4 bytes are supported; a mapping with anything else, or one
// larger than a classic frame, is invalid and neither encodes data nor decodes.
bool mapping_is_valid(const PdoMapping& mapping) noexcept {
  if (mapping.count > PdoMapping::kMaxEntries) return false;
  for (std::size_t i = 0; i < mapping.count; ++i) {
    const auto bits = mapping.entries[i].bits;
    if (bits != 8 && bits != 16 && bits != 32) return false;
  }
  return mapping.byte_size() <= CanFrame::kClassicMaxData;
}
}  // namespace

CanFrame encode_pdo(const PdoMapping& mapping, std::span<const std::int64_t> values) noexcept {
  if (!mapping_is_valid(mapping)) return make_frame(mapping.cob_id, 0);
  CanFrame frame = make_frame(mapping.cob_id, static_cast<std::uint8_t>(mapping.byte_size()));
  std::size_t offset = 0;
  for (std::size_t i = 0; i < mapping.count; ++i) {
    const std::size_t bytes = mapping.entries[i].bits / 8U;
    // Missing values are sent as zero; two's complement truncation keeps the low bytes.
    const auto raw = static_cast<std::uint64_t>(i < values.size() ? values[i] : 0);
    for (std::size_t b = 0; b < bytes; ++b) {
      frame.data[offset + b] = static_cast<std::uint8_t>((raw >> (8U * b)) & 0xFFU);
    }
    offset += bytes;
  }
  return frame;
}

bool decode_pdo(const PdoMapping& mapping, const CanFrame& frame,
                std::span<std::int64_t> values) noexcept {
  if (!mapping_is_valid(mapping) || values.size() < mapping.count) return false;
  // Exact size: a longer or shorter PDO means producer and consumer disagree on the mapping.
  if (!is_plain_data_frame(frame) || frame.id != mapping.cob_id ||
      frame.size != mapping.byte_size()) {
    return false;
  }
  std::size_t offset = 0;
  for (std::size_t i = 0; i < mapping.count; ++i) {
    const PdoEntry& entry = mapping.entries[i];
    const std::size_t bytes = entry.bits / 8U;
    std::uint64_t raw = 0;
    for (std::size_t b = 0; b < bytes; ++b) {
      raw |= static_cast<std::uint64_t>(frame.data[offset + b]) << (8U * b);
    }
    if (entry.is_signed && bytes < 8) {
      const std::uint64_t sign_bit = std::uint64_t{1} << (8U * bytes - 1U);
      raw = (raw ^ sign_bit) - sign_bit;  // sign-extend
    }
    values[i] = static_cast<std::int64_t>(raw);
    offset += bytes;
  }
  return true;
}

}  // namespace teleop::drivers::canopen
