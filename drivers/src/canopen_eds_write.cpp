// CiA 306 EDS writer and the CiA 301 data type and access tables the reader shares.
#include <algorithm>
#include <cstdio>
#include <limits>
#include <sstream>

#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/drivers/canopen/eds.hpp"

namespace teleop::drivers::canopen {

// ---- types ------------------------------------------------------------------------------------

std::string_view data_type_name(DataType type) noexcept {
  switch (type) {
    case DataType::boolean: return "BOOLEAN";
    case DataType::integer8: return "INTEGER8";
    case DataType::integer16: return "INTEGER16";
    case DataType::integer32: return "INTEGER32";
    case DataType::unsigned8: return "UNSIGNED8";
    case DataType::unsigned16: return "UNSIGNED16";
    case DataType::unsigned32: return "UNSIGNED32";
    case DataType::real32: return "REAL32";
    case DataType::visible_string: return "VISIBLE_STRING";
    case DataType::octet_string: return "OCTET_STRING";
    case DataType::unicode_string: return "UNICODE_STRING";
    case DataType::domain: return "DOMAIN";
    case DataType::real64: return "REAL64";
    case DataType::integer64: return "INTEGER64";
    case DataType::unsigned64: return "UNSIGNED64";
  }
  return "unknown data type";
}

std::uint8_t data_type_size(DataType type) noexcept {
  switch (type) {
    case DataType::boolean:
    case DataType::integer8:
    case DataType::unsigned8: return 1;
    case DataType::integer16:
    case DataType::unsigned16: return 2;
    case DataType::integer32:
    case DataType::unsigned32:
    case DataType::real32: return 4;
    case DataType::real64:
    case DataType::integer64:
    case DataType::unsigned64: return 8;
    case DataType::visible_string:
    case DataType::octet_string:
    case DataType::unicode_string:
    case DataType::domain: return 0;
  }
  return 0;
}

bool data_type_is_signed(DataType type) noexcept {
  return type == DataType::integer8 || type == DataType::integer16 || type == DataType::integer32 ||
         type == DataType::integer64;
}

bool data_type_is_integer(DataType type) noexcept {
  return type == DataType::boolean || data_type_is_signed(type) || type == DataType::unsigned8 ||
         type == DataType::unsigned16 || type == DataType::unsigned32 || type == DataType::unsigned64;
}

std::optional<std::int64_t> data_type_min(DataType type) noexcept {
  if (!data_type_is_integer(type)) return std::nullopt;
  if (!data_type_is_signed(type)) return 0;
  if (type == DataType::integer64) return std::numeric_limits<std::int64_t>::min();
  return -(std::int64_t{1} << (8U * data_type_size(type) - 1U));
}

std::optional<std::int64_t> data_type_max(DataType type) noexcept {
  if (!data_type_is_integer(type)) return std::nullopt;
  if (type == DataType::boolean) return 1;
  if (type == DataType::integer64 || type == DataType::unsigned64) return std::numeric_limits<std::int64_t>::max();
  const unsigned bits = 8U * data_type_size(type) - (data_type_is_signed(type) ? 1U : 0U);
  return (std::int64_t{1} << bits) - 1;
}

std::string_view access_type_name(AccessType access) noexcept {
  switch (access) {
    case AccessType::ro: return "ro";
    case AccessType::wo: return "wo";
    case AccessType::rw: return "rw";
    case AccessType::rwr: return "rwr";
    case AccessType::rww: return "rww";
    case AccessType::const_: return "const";
  }
  return "ro";
}

bool access_readable(AccessType access) noexcept { return access != AccessType::wo; }

bool access_writable(AccessType access) noexcept {
  return access == AccessType::wo || access == AccessType::rw || access == AccessType::rwr ||
         access == AccessType::rww;
}

std::string_view object_type_name(ObjectType type) noexcept {
  switch (type) {
    case ObjectType::null: return "NULL";
    case ObjectType::domain: return "DOMAIN";
    case ObjectType::deftype: return "DEFTYPE";
    case ObjectType::defstruct: return "DEFSTRUCT";
    case ObjectType::var: return "VAR";
    case ObjectType::array: return "ARRAY";
    case ObjectType::record: return "RECORD";
  }
  return "VAR";
}

// ---- writer -------------------------------------------------------------------------------------

namespace {

void write_entry_keys(std::ostringstream& out, const EdsEntry& e) {
  out << "ParameterName=" << e.name << "\n";
  out << "ObjectType=0x7\n";
  char type[8];
  std::snprintf(type, sizeof type, "0x%04X", static_cast<unsigned>(e.data_type));
  out << "DataType=" << type << "\n";
  out << "AccessType=" << access_type_name(e.access) << "\n";
  if (e.low_limit) out << "LowLimit=" << *e.low_limit << "\n";
  if (e.high_limit) out << "HighLimit=" << *e.high_limit << "\n";
  out << "DefaultValue=" << e.default_value << "\n";
  out << "PDOMapping=" << (e.pdo_mapping ? 1 : 0) << "\n";
}

}  // namespace

std::string write_eds(const EdsFile& file) {
  std::ostringstream out;
  const EdsFileInfo& fi = file.file_info;
  out << "; CiA 306 electronic data sheet\n\n[FileInfo]\n"
      << "FileName=" << fi.file_name << "\nFileVersion=" << unsigned{fi.file_version}
      << "\nFileRevision=" << unsigned{fi.file_revision} << "\nEDSVersion=" << fi.eds_version
      << "\nDescription=" << fi.description << "\nCreationDate=" << fi.creation_date
      << "\nCreatedBy=" << fi.created_by << "\n\n";
  const EdsDeviceInfo& di = file.device_info;
  char number[16];
  const auto hex = [&](std::optional<std::uint32_t> v) {
    std::snprintf(number, sizeof number, "0x%08X", v.value_or(0));
    return std::string(number);
  };
  out << "[DeviceInfo]\nVendorName=" << di.vendor_name << "\n";
  if (di.vendor_number) out << "VendorNumber=" << hex(di.vendor_number) << "\n";
  out << "ProductName=" << di.product_name << "\n";
  if (di.product_number) out << "ProductNumber=" << hex(di.product_number) << "\n";
  if (di.revision_number) out << "RevisionNumber=" << hex(di.revision_number) << "\n";
  out << "OrderCode=" << di.order_code << "\n";
  for (const int rate : {10, 20, 50, 125, 250, 500, 800, 1000}) {
    const bool on = std::find(di.baud_rates_kbit.begin(), di.baud_rates_kbit.end(), rate) != di.baud_rates_kbit.end();
    out << "BaudRate_" << rate << "=" << (on ? 1 : 0) << "\n";
  }
  out << "SimpleBootUpMaster=0\nSimpleBootUpSlave=" << (di.simple_boot_up_slave ? 1 : 0)
      << "\nGranularity=" << unsigned{di.granularity} << "\nDynamicChannelsSupported=0\nGroupMessaging=0"
      << "\nNrOfRXPDO=" << unsigned{di.nr_of_rx_pdo} << "\nNrOfTXPDO=" << unsigned{di.nr_of_tx_pdo}
      << "\nLSS_Supported=" << (di.lss_supported ? 1 : 0) << "\n\n";
  out << "[DummyUsage]\n";
  for (int i = 1; i <= 7; ++i) out << "Dummy000" << i << "=0\n";
  out << "\n";

  std::vector<std::uint16_t> mandatory, optional, manufacturer;
  for (const EdsObject& o : file.objects) {
    if (o.index == object::device_type || o.index == object::error_register || o.index == object::identity) {
      mandatory.push_back(o.index);
    } else if (o.index >= 0x2000 && o.index <= 0x5FFF) {
      manufacturer.push_back(o.index);
    } else {
      optional.push_back(o.index);
    }
  }
  const auto list = [&](const char* name, const std::vector<std::uint16_t>& indices) {
    out << "[" << name << "]\nSupportedObjects=" << indices.size() << "\n";
    for (std::size_t i = 0; i < indices.size(); ++i) {
      std::snprintf(number, sizeof number, "0x%04X", unsigned{indices[i]});
      out << (i + 1) << "=" << number << "\n";
    }
    out << "\n";
  };
  list("MandatoryObjects", mandatory);
  list("OptionalObjects", optional);
  list("ManufacturerObjects", manufacturer);

  for (const EdsObject& o : file.objects) {
    std::snprintf(number, sizeof number, "%04X", unsigned{o.index});
    const std::string name = number;
    out << "[" << name << "]\n";
    if (o.object_type != ObjectType::array && o.object_type != ObjectType::record) {
      if (!o.entries.empty()) write_entry_keys(out, o.entries.front());
      out << "\n";
      continue;
    }
    out << "ParameterName=" << o.name << "\nObjectType=0x" << std::hex << static_cast<unsigned>(o.object_type)
        << std::dec << "\nSubNumber=0x" << std::hex << o.entries.size() << std::dec << "\n\n";
    for (const EdsEntry& e : o.entries) {
      std::snprintf(number, sizeof number, "%X", unsigned{e.subindex});
      out << "[" << name << "sub" << number << "]\n";
      write_entry_keys(out, e);
      out << "\n";
    }
  }
  return out.str();
}

}  // namespace teleop::drivers::canopen
