#pragma once
// CiA 306 electronic data sheets (EDS): a typed object model, a reader and a writer.
//
// The reader parses the INI-style text: [FileInfo], [DeviceInfo], the object lists
// [MandatoryObjects]/[OptionalObjects]/[ManufacturerObjects] and the object sections ([1018],
// [1018sub2]); every object and key keeps the line it came from, so that a check against the file
// can say "FILE:LINE: ...". Errors are a teleop::Error of kind configuration,
// "FILE:LINE: [section] key: found X, expected Y". Unknown sections and keys are kept out of the
// model and ignored (EDS files carry many: [Comments], [DummyUsage], vendor keys).
// The writer produces an EDS of the same model (the emulator writes its dictionary with it).
// Start-up only: allocates and throws.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers::canopen {

// CiA 301 data types (the index of their definition in the dictionary, as an EDS DataType gives).
enum class DataType : std::uint16_t {
  boolean = 0x0001,
  integer8 = 0x0002,
  integer16 = 0x0003,
  integer32 = 0x0004,
  unsigned8 = 0x0005,
  unsigned16 = 0x0006,
  unsigned32 = 0x0007,
  real32 = 0x0008,
  visible_string = 0x0009,
  octet_string = 0x000A,
  unicode_string = 0x000B,
  domain = 0x000F,
  real64 = 0x0011,
  integer64 = 0x0015,
  unsigned64 = 0x001B,
};
// "UNSIGNED16", ..., "VISIBLE_STRING"; "DataType 0xNNNN" is never returned (all values named).
[[nodiscard]] std::string_view data_type_name(DataType type) noexcept;
// Bytes of a fixed-size type (1, 2, 4, 8); 0 for strings and domains (any length).
[[nodiscard]] std::uint8_t data_type_size(DataType type) noexcept;
[[nodiscard]] bool data_type_is_signed(DataType type) noexcept;   // integer8..integer64
[[nodiscard]] bool data_type_is_integer(DataType type) noexcept;  // boolean, integers, unsigneds
// Smallest and largest value of an integer type (booleans: 0..1); nullopt otherwise. Unsigned64
// is clamped to INT64_MAX.
[[nodiscard]] std::optional<std::int64_t> data_type_min(DataType type) noexcept;
[[nodiscard]] std::optional<std::int64_t> data_type_max(DataType type) noexcept;

// EDS AccessType. rwr/rww: read-write, mapped to a TPDO / RPDO by preference.
enum class AccessType : std::uint8_t { ro, wo, rw, rwr, rww, const_ };
[[nodiscard]] std::string_view access_type_name(AccessType access) noexcept;  // "ro", ..., "const"
[[nodiscard]] bool access_readable(AccessType access) noexcept;  // all but wo
[[nodiscard]] bool access_writable(AccessType access) noexcept;  // wo, rw, rwr, rww

// EDS ObjectType (CiA 301 object codes).
enum class ObjectType : std::uint8_t { null = 0, domain = 2, deftype = 5, defstruct = 6, var = 7, array = 8, record = 9 };
[[nodiscard]] std::string_view object_type_name(ObjectType type) noexcept;  // "VAR", "ARRAY", ...

// One value: a VAR object (subindex 0) or one sub-index of an ARRAY/RECORD ([IIIIsubS]).
struct EdsEntry {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::string name;                     // ParameterName
  ObjectType object_type = ObjectType::var;
  DataType data_type = DataType::unsigned8;
  AccessType access = AccessType::ro;
  bool pdo_mapping = false;             // PDOMapping=1
  std::string default_value;            // DefaultValue as written ("" if absent); may use $NODEID
  std::optional<std::int64_t> low_limit;   // LowLimit, if given
  std::optional<std::int64_t> high_limit;  // HighLimit, if given
  // Lines (1-based) in the file; 0 = key absent.
  struct Lines {
    int section = 0;
    int parameter_name = 0;
    int data_type = 0;
    int access_type = 0;
    int default_value = 0;
    int pdo_mapping = 0;
    int low_limit = 0;
    int high_limit = 0;
  } lines;

  // DefaultValue as a number, "$NODEID" terms replaced by `node` (CiA 306: "$NODEID+0x180",
  // "0x180+$NODEID"); nullopt when absent, a string type, or not a number.
  [[nodiscard]] std::optional<std::int64_t> default_number(NodeId node = 0) const noexcept;
};

// One object: [IIII] with, for ARRAY/RECORD, its sub-indices.
struct EdsObject {
  std::uint16_t index = 0;
  std::string name;                  // ParameterName
  ObjectType object_type = ObjectType::var;
  std::uint8_t sub_number = 0;       // SubNumber (0 for a VAR)
  int line = 0;                      // line of [IIII]
  // A VAR: exactly one entry, subindex 0, carrying the section's own keys. An ARRAY/RECORD: its
  // [IIIIsubS] sections in file order.
  std::vector<EdsEntry> entries;

  [[nodiscard]] const EdsEntry* find(std::uint8_t subindex) const noexcept;
};

struct EdsFileInfo {
  std::string file_name, description, created_by, creation_date, eds_version = "4.0";
  std::uint8_t file_version = 1, file_revision = 0;
};

struct EdsDeviceInfo {
  std::string vendor_name, product_name;
  std::optional<std::uint32_t> vendor_number, product_number, revision_number;  // 0x1018:1..3
  std::string order_code;
  std::uint8_t nr_of_rx_pdo = 0, nr_of_tx_pdo = 0;
  std::uint8_t granularity = 8;
  bool simple_boot_up_slave = true;
  bool lss_supported = false;
  // BaudRate_10 ... BaudRate_1000 (kbit/s) that are 1.
  std::vector<int> baud_rates_kbit;
  int line = 0;  // line of [DeviceInfo], 0 = absent
};

enum class ObjectList : std::uint8_t { mandatory, optional, manufacturer };

struct EdsFile {
  std::string source;  // the path or name used in messages
  EdsFileInfo file_info;
  EdsDeviceInfo device_info;
  std::vector<EdsObject> objects;  // ascending index
  // Indices as the three object lists give them (the reader checks each has a section).
  std::vector<std::uint16_t> mandatory, optional, manufacturer;

  [[nodiscard]] const EdsObject* find(std::uint16_t index) const noexcept;
  [[nodiscard]] const EdsEntry* find(std::uint16_t index, std::uint8_t subindex) const noexcept;
  // "FILE:LINE" of an entry (its section's line when `line` is 0), for messages.
  [[nodiscard]] std::string where(int line) const;
};

// Parses EDS text; `source` names it in messages. Throws Error(configuration).
[[nodiscard]] EdsFile parse_eds(std::string_view text, const std::string& source);
// Reads and parses a file; throws Error(configuration) naming the path if it cannot be read.
[[nodiscard]] EdsFile load_eds(const std::string& path);

// CiA 306 text of a model: [FileInfo], [DeviceInfo], the three object lists (from `objects`, by
// index: 0x1000, 0x1001, 0x1018 mandatory; 0x2000..0x5FFF manufacturer; the rest optional), then
// each object. Line numbers of the model are ignored. parse_eds(write_eds(f)) equals f's objects.
[[nodiscard]] std::string write_eds(const EdsFile& file);

}  // namespace teleop::drivers::canopen
