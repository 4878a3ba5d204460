#pragma once
// CANopen (CiA 301) frame codecs, both directions: the master side (teleopd) and the device side
// (the drive emulator) use the same functions, so a frame is described in exactly one place.
// Pure functions: no state, no allocation, noexcept. Decoders return std::nullopt for frames that
// are not of their kind or are malformed (wrong id range, wrong size, bad command specifier).
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

#include "teleop/drivers/can_frame.hpp"

namespace teleop::drivers::canopen {

using NodeId = std::uint8_t;  // 1..127; 0 addresses all nodes in NMT

// Default COB-ID bases (docs/design.md "CAN profile"); each is overridable in the config.
struct CobIds {
  std::uint16_t nmt = 0x000;
  std::uint16_t sync = 0x080;
  std::uint16_t emcy_base = 0x080;
  std::array<std::uint16_t, 4> tpdo_base{0x180, 0x280, 0x380, 0x480};
  std::array<std::uint16_t, 4> rpdo_base{0x200, 0x300, 0x400, 0x500};
  std::uint16_t sdo_request_base = 0x600;   // client -> server
  std::uint16_t sdo_response_base = 0x580;  // server -> client
  std::uint16_t heartbeat_base = 0x700;
  bool operator==(const CobIds&) const = default;
};

// ---- NMT -------------------------------------------------------------------------------------
enum class NmtCommand : std::uint8_t {
  start = 0x01,
  stop = 0x02,
  enter_pre_operational = 0x80,
  reset_node = 0x81,
  reset_communication = 0x82,
};
struct NmtMessage {
  NmtCommand command;
  NodeId node;  // 0 = all nodes
};
[[nodiscard]] CanFrame encode_nmt(const NmtMessage& msg, const CobIds& ids = {}) noexcept;
[[nodiscard]] std::optional<NmtMessage> decode_nmt(const CanFrame& frame, const CobIds& ids = {}) noexcept;

// ---- SYNC ------------------------------------------------------------------------------------
[[nodiscard]] CanFrame encode_sync(const CobIds& ids = {}) noexcept;  // no counter, DLC 0
[[nodiscard]] bool is_sync(const CanFrame& frame, const CobIds& ids = {}) noexcept;

// ---- Heartbeat / boot-up (NMT error control) ---------------------------------------------------
enum class NmtState : std::uint8_t {
  boot_up = 0x00,
  stopped = 0x04,
  operational = 0x05,
  pre_operational = 0x7F,
};
struct Heartbeat {
  NodeId node;
  NmtState state;
};
[[nodiscard]] CanFrame encode_heartbeat(const Heartbeat& hb, const CobIds& ids = {}) noexcept;
[[nodiscard]] std::optional<Heartbeat> decode_heartbeat(const CanFrame& frame, const CobIds& ids = {}) noexcept;

// ---- SDO: expedited and segmented transfers (CiA 301 7.2.4.3) -------------------------------
// Block transfers are not supported: their command specifiers (5, 6) do not decode, and a server
// answers them with abort 0x05040001.
enum class SdoKind : std::uint8_t {
  download_request,   // client -> server: expedited write of `value` (size bytes) to index:sub
  download_response,  // server -> client: initiate download acknowledged (expedited or segmented)
  upload_request,     // client -> server: read index:sub
  upload_response,    // server -> client: expedited `value` (size bytes) of index:sub
  abort,              // either direction: `abort_code`
  // Segmented transfers. An initiate carries index:sub and the byte count in `value` (size != 0:
  // the count is indicated, s = 1; size 0: not indicated). Segments carry no index: `toggle`
  // alternates from 0, `data[0..size)` holds 0..7 bytes, `last` marks the final segment (c = 1).
  download_initiate,          // client -> server: a segmented write of `value` bytes follows
  download_segment,           // client -> server: toggle, last, data
  download_segment_response,  // server -> client: toggle of the segment acknowledged
  upload_initiate_response,   // server -> client: a segmented read of `value` bytes follows
  upload_segment_request,     // client -> server: toggle
  upload_segment,             // server -> client: toggle, last, data
};
struct SdoMessage {
  SdoKind kind;
  NodeId node;  // the server's node id
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint32_t value = 0;  // little-endian payload, zero-extended; byte count of an initiate
  std::uint8_t size = 0;    // 1..4 for download_request / upload_response; 0 = size not indicated
  std::uint32_t abort_code = 0;
  bool toggle = false;                // segments and their responses
  bool last = false;                  // segments: no more segments to follow
  std::array<std::uint8_t, 7> data{};  // segments: data[0..size), size 0..7
};
// Requests travel on sdo_request_base + node, responses and server aborts on sdo_response_base +
// node; `to_server` selects the direction of an abort.
[[nodiscard]] CanFrame encode_sdo(const SdoMessage& msg, bool to_server, const CobIds& ids = {}) noexcept;
// Decodes a frame on either SDO channel; `to_server` tells which channel it was on.
struct DecodedSdo {
  SdoMessage message;
  bool to_server;
};
[[nodiscard]] std::optional<DecodedSdo> decode_sdo(const CanFrame& frame, const CobIds& ids = {}) noexcept;
// CiA 301 abort code names, e.g. 0x06020000 -> "object does not exist in the object dictionary":
// the one table of abort codes in words (the client's messages and teleopd's boot checks use it).
[[nodiscard]] std::string_view sdo_abort_text(std::uint32_t abort_code) noexcept;

namespace sdo_abort {
inline constexpr std::uint32_t toggle_bit = 0x05030000;
inline constexpr std::uint32_t timeout = 0x05040000;
inline constexpr std::uint32_t bad_command = 0x05040001;
inline constexpr std::uint32_t out_of_memory = 0x05040005;
inline constexpr std::uint32_t unsupported_access = 0x06010000;
inline constexpr std::uint32_t write_only = 0x06010001;
inline constexpr std::uint32_t read_only = 0x06010002;
inline constexpr std::uint32_t no_object = 0x06020000;
inline constexpr std::uint32_t not_mappable = 0x06040041;
inline constexpr std::uint32_t length_mismatch = 0x06070010;
inline constexpr std::uint32_t length_too_high = 0x06070012;
inline constexpr std::uint32_t length_too_low = 0x06070013;
inline constexpr std::uint32_t no_subindex = 0x06090011;
inline constexpr std::uint32_t value_range = 0x06090030;
inline constexpr std::uint32_t value_too_high = 0x06090031;
inline constexpr std::uint32_t value_too_low = 0x06090032;
inline constexpr std::uint32_t general = 0x08000000;
inline constexpr std::uint32_t device_state = 0x08000022;
}  // namespace sdo_abort

// ---- EMCY --------------------------------------------------------------------------------------
struct Emcy {
  NodeId node;
  std::uint16_t error_code = 0;      // 0x0000 = error reset / no error
  std::uint8_t error_register = 0;   // object 0x1001
  std::array<std::uint8_t, 5> vendor{};
};
[[nodiscard]] CanFrame encode_emcy(const Emcy& emcy, const CobIds& ids = {}) noexcept;
[[nodiscard]] std::optional<Emcy> decode_emcy(const CanFrame& frame, const CobIds& ids = {}) noexcept;
// A text for the common CiA 301/402 error codes (by exact code, then by class), never empty.
[[nodiscard]] std::string_view emcy_text(std::uint16_t error_code) noexcept;

// ---- PDO ---------------------------------------------------------------------------------------
struct PdoEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t bits = 0;  // 8, 16 or 32
  bool is_signed = false;
};
struct PdoMapping {
  static constexpr std::size_t kMaxEntries = 8;
  std::uint16_t cob_id = 0;
  std::array<PdoEntry, kMaxEntries> entries{};
  std::uint8_t count = 0;

  [[nodiscard]] std::size_t byte_size() const noexcept;  // sum of entry sizes (<= 8 for classic CAN)
};
// Packs values[i] (one per entry, truncated to the entry's width) into a frame on mapping.cob_id.
[[nodiscard]] CanFrame encode_pdo(const PdoMapping& mapping, std::span<const std::int64_t> values) noexcept;
// Unpacks a frame into values (sign-extended for signed entries). False if the id or size is wrong.
[[nodiscard]] bool decode_pdo(const PdoMapping& mapping, const CanFrame& frame,
                              std::span<std::int64_t> values) noexcept;

}  // namespace teleop::drivers::canopen
