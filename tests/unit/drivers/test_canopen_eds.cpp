// CiA 306 EDS reader against hand-written files: the object model, lines for messages, $NODEID,
// compact arrays, and every refusal naming FILE:LINE, the key, what was found and expected.
// The writer is checked by a round trip; the emulator's files by tests/unit/sim/test_drive_sdo.cpp.
#include <gtest/gtest.h>

#include <string>

#include "teleop/drivers/canopen/eds.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers::canopen {
namespace {

// A small vendor-style file: comments, CRLF, mixed-case keys, an unknown section.
const std::string kEds =
    "; written by hand\r\n"
    "[FileInfo]\r\n"
    "FileName=drive.eds\r\n"
    "FileVersion=2\r\n"
    "[DeviceInfo]\r\n"
    "VendorName=ACME\r\n"
    "VendorNumber=0x0000009A\r\n"
    "ProductNumber=0x402\r\n"
    "BaudRate_500=1\r\n"
    "BaudRate_1000=1\r\n"
    "NrOfRXPDO=4\r\n"
    "[Comments]\r\n"
    "Lines=0\r\n"
    "[MandatoryObjects]\r\n"
    "SupportedObjects=2\r\n"
    "1=0x1000\r\n"
    "2=0x1018\r\n"
    "[OptionalObjects]\r\n"
    "SupportedObjects=2\r\n"
    "1=0x1400\r\n"
    "2=0x6071\r\n"
    "[ManufacturerObjects]\r\n"
    "SupportedObjects=1\r\n"
    "1=0x2100\r\n"
    "[1000]\r\n"
    "ParameterName=Device type\r\n"
    "ObjectType=0x7\r\n"
    "DataType=0x0007\r\n"
    "AccessType=ro\r\n"
    "DefaultValue=0x00020192\r\n"
    "PDOMapping=0\r\n"
    "[1018]\r\n"
    "ParameterName=Identity\r\n"
    "ObjectType=0x9\r\n"
    "SubNumber=2\r\n"
    "[1018sub0]\r\n"
    "ParameterName=Highest sub-index\r\n"
    "DataType=0x0005\r\n"
    "AccessType=const\r\n"
    "DefaultValue=1\r\n"
    "[1018sub1]\r\n"
    "ParameterName=Vendor-ID\r\n"
    "DataType=0x0007\r\n"
    "accesstype=RO\r\n"
    "[1400]\r\n"
    "ParameterName=RPDO1\r\n"
    "ObjectType=0x9\r\n"
    "SubNumber=2\r\n"
    "[1400sub0]\r\n"
    "ParameterName=Highest\r\n"
    "DataType=0x0005\r\n"
    "AccessType=const\r\n"
    "DefaultValue=5\r\n"
    "[1400sub1]\r\n"
    "ParameterName=COB-ID\r\n"
    "DataType=0x0007\r\n"
    "AccessType=rw\r\n"
    "DefaultValue=$NODEID+0x200\r\n"
    "[6071]\r\n"
    "ParameterName=Target torque\r\n"
    "DataType=0x0003\r\n"
    "AccessType=rww\r\n"
    "PDOMapping=1\r\n"
    "LowLimit=-3000\r\n"
    "HighLimit=3000\r\n"
    "DefaultValue=0\r\n"
    "[2100]\r\n"
    "ParameterName=Current loop gains\r\n"
    "ObjectType=0x8\r\n"
    "DataType=0x0006\r\n"
    "AccessType=rw\r\n"
    "CompactSubObj=3\r\n"
    "DefaultValue=010\r\n";

std::string refusal(const std::string& text) {
  try {
    (void)parse_eds(text, "bad.eds");
  } catch (const Error& error) {
    EXPECT_EQ(error.kind(), ErrorKind::configuration);
    return error.what();
  }
  return "accepted";
}

TEST(Eds, ReadsTheObjectModelWithLines) {
  const EdsFile eds = parse_eds(kEds, "drive.eds");
  EXPECT_EQ(eds.file_info.file_name, "drive.eds");
  EXPECT_EQ(eds.file_info.file_version, 2);
  EXPECT_EQ(eds.device_info.vendor_name, "ACME");
  EXPECT_EQ(eds.device_info.vendor_number, 0x9AU);
  EXPECT_EQ(eds.device_info.product_number, 0x402U);
  EXPECT_FALSE(eds.device_info.revision_number.has_value());
  EXPECT_EQ(eds.device_info.baud_rates_kbit, (std::vector<int>{500, 1000}));
  EXPECT_EQ(eds.device_info.nr_of_rx_pdo, 4);
  EXPECT_EQ(eds.mandatory, (std::vector<std::uint16_t>{0x1000, 0x1018}));
  EXPECT_EQ(eds.manufacturer, (std::vector<std::uint16_t>{0x2100}));
  ASSERT_EQ(eds.objects.size(), 5U);

  const EdsEntry* type = eds.find(0x1000, 0);
  ASSERT_NE(type, nullptr);
  EXPECT_EQ(type->name, "Device type");
  EXPECT_EQ(type->data_type, DataType::unsigned32);
  EXPECT_EQ(type->access, AccessType::ro);
  EXPECT_EQ(type->default_number(), 0x00020192);
  EXPECT_EQ(type->lines.section, 25);
  EXPECT_EQ(type->lines.access_type, 29);
  EXPECT_EQ(eds.where(type->lines.access_type), "drive.eds:29");

  const EdsObject* identity = eds.find(0x1018);
  ASSERT_NE(identity, nullptr);
  EXPECT_EQ(identity->object_type, ObjectType::record);
  EXPECT_EQ(identity->sub_number, 2);
  EXPECT_EQ(identity->line, 32);
  EXPECT_EQ(eds.find(0x1018, 1)->access, AccessType::ro);  // keys and values case-insensitive
  EXPECT_EQ(eds.find(0x1018, 2), nullptr);

  EXPECT_EQ(eds.find(0x1400, 1)->default_number(3), 0x203);  // $NODEID+0x200 for node 3

  const EdsEntry* torque = eds.find(0x6071, 0);
  EXPECT_EQ(torque->data_type, DataType::integer16);
  EXPECT_TRUE(torque->pdo_mapping);
  EXPECT_EQ(torque->low_limit, -3000);
  EXPECT_EQ(torque->high_limit, 3000);
  EXPECT_EQ(torque->lines.high_limit, torque->lines.low_limit + 1);
  EXPECT_TRUE(access_writable(torque->access));

  // CompactSubObj=3: sub 0 = 3, subs 1..3 of the object's type; 010 is octal (CiA 306).
  const EdsObject* gains = eds.find(0x2100);
  ASSERT_EQ(gains->entries.size(), 4U);
  EXPECT_EQ(gains->entries[0].default_number(), 3);
  EXPECT_EQ(gains->entries[3].subindex, 3);
  EXPECT_EQ(gains->entries[3].data_type, DataType::unsigned16);
  EXPECT_EQ(gains->entries[3].default_number(), 8);
}

TEST(Eds, WriterRoundTrips) {
  const EdsFile eds = parse_eds(kEds, "drive.eds");
  const EdsFile again = parse_eds(write_eds(eds), "again.eds");
  ASSERT_EQ(again.objects.size(), eds.objects.size());
  for (std::size_t i = 0; i < eds.objects.size(); ++i) {
    const EdsObject& a = eds.objects[i];
    const EdsObject& b = again.objects[i];
    EXPECT_EQ(a.index, b.index);
    EXPECT_EQ(a.name, b.name);
    ASSERT_EQ(a.entries.size(), b.entries.size()) << std::hex << a.index;
    for (std::size_t j = 0; j < a.entries.size(); ++j) {
      EXPECT_EQ(a.entries[j].subindex, b.entries[j].subindex);
      EXPECT_EQ(a.entries[j].data_type, b.entries[j].data_type);
      EXPECT_EQ(a.entries[j].access, b.entries[j].access);
      EXPECT_EQ(a.entries[j].pdo_mapping, b.entries[j].pdo_mapping);
      EXPECT_EQ(a.entries[j].default_number(7), b.entries[j].default_number(7));
      EXPECT_EQ(a.entries[j].low_limit, b.entries[j].low_limit);
      EXPECT_EQ(a.entries[j].high_limit, b.entries[j].high_limit);
    }
  }
  EXPECT_EQ(again.device_info.vendor_number, 0x9AU);
  EXPECT_EQ(again.device_info.baud_rates_kbit, eds.device_info.baud_rates_kbit);
  EXPECT_EQ(again.mandatory, (std::vector<std::uint16_t>{0x1000, 0x1018}));
}

TEST(Eds, RefusalsNameFileLineKeyFoundExpected) {
  const std::string var = "[1000]\nParameterName=x\nDataType=0x0007\nAccessType=ro\n";
  EXPECT_EQ(refusal("[1000]\nParameterName=x\nDataType=0x0007\nAccessType=rx\n"),
            "bad.eds:4: [1000] AccessType: found 'rx', expected ro, wo, rw, rwr, rww or const");
  EXPECT_EQ(refusal("[1000]\nParameterName=x\nDataType=0x0099\nAccessType=ro\n"),
            "bad.eds:3: [1000] DataType: found '0x0099', expected a CiA 301 basic data type (0x0001..0x000B, "
            "0x000F, 0x0011, 0x0015, 0x001B)");
  EXPECT_EQ(refusal("[1000]\nParameterName=x\nAccessType=ro\n"),
            "bad.eds:1: [1000] DataType: found nothing, expected a DataType (0x0001..0x001B)");
  EXPECT_EQ(refusal(var + "DefaultValue=12z\n"),
            "bad.eds:5: [1000] DefaultValue: found '12z', expected a number (or $NODEID+number) for UNSIGNED32");
  EXPECT_EQ(refusal(var + "PDOMapping=2\n"), "bad.eds:5: [1000] PDOMapping: found '2', expected an integer in [0, 1]");
  EXPECT_EQ(refusal(var + "LowLimit=5\nHighLimit=4\n"),
            "bad.eds:6: [1000] HighLimit: found 4, expected a value >= LowLimit 5");
  EXPECT_EQ(refusal(var + "AccessType=rw\n"),
            "bad.eds:5: [1000] AccessType: found a second value, expected each key once (the first is at line 4)");
  EXPECT_EQ(refusal(var + "[1000]\n"),
            "bad.eds:5: section [1000]: found a second one, expected each section once (the first is at line 1)");
  EXPECT_EQ(refusal("[MandatoryObjects]\nSupportedObjects=1\n1=0x1001\n" + var),
            "bad.eds:1: object list: found 0x1001, expected a section [1001]");
  EXPECT_EQ(refusal("[MandatoryObjects]\nSupportedObjects=2\n1=0x1000\n" + var),
            "bad.eds:2: [MandatoryObjects] 2: found nothing, expected entries 1..2 (SupportedObjects=2)");
  EXPECT_EQ(refusal("[1018]\nParameterName=Identity\nObjectType=0x9\nSubNumber=2\n[1018sub0]\n"
                    "ParameterName=n\nDataType=0x0005\nAccessType=const\n"),
            "bad.eds:4: [1018] SubNumber: found '2', expected 1, the number of its [1018subN] sections");
  EXPECT_EQ(refusal("[1018sub1]\nParameterName=n\nDataType=0x0007\nAccessType=ro\n"),
            "bad.eds:1: section [1018sub1]: found no object, expected a section [1018] first");
  EXPECT_EQ(refusal("ParameterName=x\n"), "bad.eds:1: line: found 'ParameterName=x', expected a [section] first");
  EXPECT_EQ(refusal("[1000\n"), "bad.eds:1: section: found '[1000', expected [NAME]");
  EXPECT_EQ(refusal(var + "junk\n"), "bad.eds:5: [1000]: found 'junk', expected KEY=VALUE");
}

TEST(Eds, TypeTables) {
  EXPECT_EQ(data_type_name(DataType::visible_string), "VISIBLE_STRING");
  EXPECT_EQ(data_type_size(DataType::integer16), 2);
  EXPECT_EQ(data_type_size(DataType::domain), 0);
  EXPECT_EQ(data_type_min(DataType::integer8), -128);
  EXPECT_EQ(data_type_max(DataType::integer8), 127);
  EXPECT_EQ(data_type_max(DataType::unsigned32), 0xFFFF'FFFF);
  EXPECT_FALSE(data_type_min(DataType::real32).has_value());
  EXPECT_TRUE(access_readable(AccessType::const_));
  EXPECT_FALSE(access_writable(AccessType::const_));
  EXPECT_FALSE(access_readable(AccessType::wo));
  EXPECT_EQ(access_type_name(AccessType::const_), "const");
  EXPECT_EQ(object_type_name(ObjectType::record), "RECORD");
}

TEST(Eds, LoadNamesAMissingFile) {
  try {
    (void)load_eds("/nonexistent/drive.eds");
    FAIL() << "accepted";
  } catch (const Error& error) {
    EXPECT_EQ(std::string(error.what()), "/nonexistent/drive.eds: cannot read the EDS file");
  }
}

}  // namespace
}  // namespace teleop::drivers::canopen
