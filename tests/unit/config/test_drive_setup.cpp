// An axis's real-drive setup keys (config/src/drive_setup.cpp): identity and sdo reach the drive
// client with their file positions, and --check-config checks the PDO mapping and the sdo entries
// against the axis's EDS, each mismatch named by the config's and the EDS's file:line.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/drivers/canopen/eds.hpp"

namespace teleop::config {
namespace {

namespace co = drivers::canopen;

std::string config_text(const std::string& master_axis_extra) {
  return "buses: [{name: sim0, interface: sim, max_load: 0.9}]\n"
         "devices:\n"
         "  master:\n"
         "    axes:\n"
         "      - bus: sim0\n"
         "        node: 1\n"
         "        counts_per_unit: 1.0e7\n"
         "        rated_torque_mnm: 10000\n" +
         master_axis_extra +
         "  slave: {axes: [{bus: sim0, node: 2, counts_per_unit: 1.0e7, rated_torque_mnm: 10000, limits: off}]}\n"
         "safety: {max_missed_cycles: 3, max_position_error: 0.5, max_velocity: 5.0, min_tank_energy: 0.0, "
         "drive_deadline_ms: 3}\n";
}

TEST(DriveSetup, IdentityAndSdoEntriesReachTheDriveClientWithTheirLines) {
  const auto cfg = parse_teleopd_config(config_text("        identity: {vendor: 0xFB, serial: 12345}\n"
                                                    "        sdo:\n"
                                                    "          - {index: 0x2100, sub: 1, type: u16, value: 300}\n"
                                                    "          - {index: 0x2101, type: INTEGER32, value: -10}\n"),
                                        "lab.yaml");
  const auto drive = cfg.drive_config(true, 0);
  EXPECT_TRUE(drive.check_device);
  EXPECT_EQ(drive.identity.fields[0], 0xFBU);
  EXPECT_FALSE(drive.identity.fields[1].has_value());
  EXPECT_EQ(drive.identity.fields[3], 12345U);
  ASSERT_EQ(drive.extra_sdo_writes.size(), 2U);
  EXPECT_EQ(drive.extra_sdo_writes[0].index, 0x2100);
  EXPECT_EQ(drive.extra_sdo_writes[0].subindex, 1);
  EXPECT_EQ(drive.extra_sdo_writes[0].size, 2);
  EXPECT_EQ(drive.extra_sdo_writes[0].value, 300U);
  EXPECT_EQ(drive.extra_sdo_writes[0].origin, "lab.yaml:11:13 (devices.master.axes[0].sdo[0])");
  EXPECT_EQ(drive.extra_sdo_writes[1].value, 0xFFFF'FFF6U);  // two's complement, 4 bytes
  EXPECT_EQ(drive.extra_sdo_writes[1].size, 4);
  EXPECT_EQ(drive.extra_sdo_writes[1].origin, "lab.yaml:12:13 (devices.master.axes[0].sdo[1])");
  // The other side has none, but is checked too.
  const auto slave = cfg.drive_config(false, 0);
  EXPECT_TRUE(slave.check_device);
  EXPECT_TRUE(slave.extra_sdo_writes.empty());
  EXPECT_FALSE(slave.identity.any());
}

TEST(DriveSetup, RelativeEdsPathIsTheConfigFilesNeighbour) {
  const auto cfg = parse_teleopd_config(config_text("        eds: drives/epos4.eds\n"), "/etc/teleopd/lab.yaml");
  EXPECT_EQ(cfg.devices.master[0].eds, "/etc/teleopd/drives/epos4.eds");
  EXPECT_EQ(cfg.devices.master[0].eds_where, "/etc/teleopd/lab.yaml:9:14: devices.master.axes[0].eds");
}

// ---- the EDS check ------------------------------------------------------------------------------

co::EdsEntry entry(std::uint16_t index, std::uint8_t sub, co::DataType type, co::AccessType access, bool map,
                   co::ObjectType object_type = co::ObjectType::var) {
  co::EdsEntry e;
  e.index = index;
  e.subindex = sub;
  e.name = "object";
  e.object_type = object_type;
  e.data_type = type;
  e.access = access;
  e.pdo_mapping = map;
  e.default_value = "0";
  return e;
}

void add_var(co::EdsFile& f, co::EdsEntry e) {
  co::EdsObject o;
  o.index = e.index;
  o.name = e.name;
  o.object_type = co::ObjectType::var;
  o.entries.push_back(std::move(e));
  f.objects.push_back(std::move(o));
}

void add_record(co::EdsFile& f, std::uint16_t index, std::vector<co::EdsEntry> subs) {
  co::EdsObject o;
  o.index = index;
  o.name = "record";
  o.object_type = co::ObjectType::record;
  co::EdsEntry count = entry(index, 0, co::DataType::unsigned8, co::AccessType::ro, false, co::ObjectType::var);
  count.default_value = std::to_string(subs.back().subindex);
  o.entries.push_back(count);
  for (auto& s : subs) o.entries.push_back(std::move(s));
  o.sub_number = static_cast<std::uint8_t>(o.entries.size());
  f.objects.push_back(std::move(o));
}

// The objects teleopd uses on a drive, plus a vendor object 0x2100:01 limited to [0, 1000].
co::EdsFile drive_eds() {
  using co::AccessType;
  using co::DataType;
  co::EdsFile f;
  f.device_info.vendor_name = "Test";
  f.device_info.product_name = "Drive";
  f.device_info.vendor_number = 0xFB;
  add_var(f, entry(0x1000, 0, DataType::unsigned32, AccessType::ro, false));
  add_record(f, 0x1016, {entry(0x1016, 1, DataType::unsigned32, AccessType::rw, false)});
  add_var(f, entry(0x1017, 0, DataType::unsigned16, AccessType::rw, false));
  add_record(f, 0x1400, {entry(0x1400, 1, DataType::unsigned32, AccessType::rw, false),
                         entry(0x1400, 2, DataType::unsigned8, AccessType::rw, false),
                         entry(0x1400, 5, DataType::unsigned16, AccessType::rw, false)});
  co::EdsEntry vendor = entry(0x2100, 1, DataType::unsigned16, AccessType::rw, false);
  vendor.low_limit = 0;
  vendor.high_limit = 1000;
  add_record(f, 0x2100, {vendor});
  add_var(f, entry(0x6040, 0, DataType::unsigned16, AccessType::rww, true));
  add_var(f, entry(0x6041, 0, DataType::unsigned16, AccessType::ro, true));
  add_var(f, entry(0x6060, 0, DataType::integer8, AccessType::rw, false));
  add_var(f, entry(0x6064, 0, DataType::integer32, AccessType::ro, true));
  add_var(f, entry(0x606C, 0, DataType::integer32, AccessType::ro, true));
  add_var(f, entry(0x6071, 0, DataType::integer16, AccessType::rww, true));
  add_var(f, entry(0x6077, 0, DataType::integer16, AccessType::ro, true));
  return f;
}

class EdsCheck : public testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("teleop-drive-setup-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Writes the EDS, returns the config that points at it (relative path, config in the same dir).
  TeleopdConfig with_eds(const co::EdsFile& eds, const std::string& extra = "") {
    std::ofstream(dir_ / "drive.eds") << co::write_eds(eds);
    parsed_ = co::load_eds((dir_ / "drive.eds").string());
    return parse_teleopd_config(config_text("        eds: drive.eds\n" + extra), (dir_ / "lab.yaml").string());
  }
  // "DIR/drive.eds:LINE" of a key of an entry, from the file as written.
  std::string eds_line(std::uint16_t index, std::uint8_t sub, int co::EdsEntry::Lines::*key) {
    const co::EdsEntry* e = parsed_.find(index, sub);
    EXPECT_NE(e, nullptr);
    return parsed_.where(e ? e->lines.*key : 0);
  }
  std::string lab() const { return (dir_ / "lab.yaml").string(); }
  std::string eds_path() const { return (dir_ / "drive.eds").string(); }

  std::filesystem::path dir_;
  co::EdsFile parsed_;
};

std::string refusal(const TeleopdConfig& cfg) {
  try {
    (void)check_eds_files(cfg);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "accepted";
}

TEST_F(EdsCheck, AMatchingEdsIsAccepted) {
  const auto cfg = with_eds(drive_eds(), "        sdo: [{index: 0x2100, sub: 1, type: u16, value: 1000}]\n");
  EXPECT_EQ(check_eds_files(cfg),
            "master axis 0: " + eds_path() + ": PDO mapping and 1 sdo entries match the EDS\n");
  std::ostringstream out, err;
  std::ofstream(dir_ / "lab.yaml") << config_text("        eds: drive.eds\n");
  EXPECT_EQ(check_config_command(lab(), out, err), 0) << err.str();
  EXPECT_NE(out.str().find("PDO mapping and 0 sdo entries match the EDS"), std::string::npos) << out.str();
}

TEST_F(EdsCheck, AnObjectThatIsNotPdoMappableIsNamedInBothFiles) {
  co::EdsFile eds = drive_eds();
  for (auto& o : eds.objects) {
    if (o.index == 0x6077) o.entries[0].pdo_mapping = false;
  }
  const auto cfg = with_eds(eds);
  EXPECT_EQ(refusal(cfg), lab() + ":9:14: devices.master.axes[0].eds: master axis 0 uses 0x6077:00 (TPDO2 entry 2): "
                               "found PDOMapping=0 at " +
                               eds_line(0x6077, 0, &co::EdsEntry::Lines::pdo_mapping) +
                               ": [6077], expected a PDO-mappable object");
}

TEST_F(EdsCheck, SdoEntryOutOfTheEdsRangeWrongTypeMissingOrReadOnly) {
  co::EdsFile eds = drive_eds();
  add_var(eds, entry(0x2200, 0, co::DataType::unsigned8, co::AccessType::ro, false));
  const auto cfg = with_eds(eds,
                            "        sdo:\n"
                            "          - {index: 0x2100, sub: 1, type: u16, value: 1001}\n"
                            "          - {index: 0x2100, sub: 1, type: u32, value: 5}\n"
                            "          - {index: 0x2300, sub: 0, type: u8, value: 1}\n"
                            "          - {index: 0x2200, sub: 0, type: u8, value: 1}\n");
  const std::string l = lab();
  EXPECT_EQ(refusal(cfg),
            l + ":11:13: devices.master.axes[0].sdo[0]: found 0x2100:01 UNSIGNED16 = 1001, expected a value in [0, "
                "1000] (" + eds_line(0x2100, 1, &co::EdsEntry::Lines::high_limit) + ": [2100sub1])\n" +
            l + ":12:13: devices.master.axes[0].sdo[1]: found 0x2100:01 UNSIGNED32 = 5, expected type UNSIGNED16 (" +
                eds_line(0x2100, 1, &co::EdsEntry::Lines::data_type) + ": [2100sub1])\n" +
            l + ":13:13: devices.master.axes[0].sdo[2]: found 0x2300:00 UNSIGNED8 = 1, expected an object of " +
                eds_path() + " (it has no 0x2300:00)\n" +
            l + ":14:13: devices.master.axes[0].sdo[3]: found 0x2200:00 UNSIGNED8 = 1, expected a read-write object "
                "(each entry is written, then read back); " + eds_line(0x2200, 0, &co::EdsEntry::Lines::access_type) +
                ": [2200] has AccessType=ro");
}

TEST_F(EdsCheck, AMissingObjectOfTheMappingAndAnIdentityTheEdsContradicts) {
  co::EdsFile eds = drive_eds();
  std::erase_if(eds.objects, [](const co::EdsObject& o) { return o.index == 0x606C; });
  const auto cfg = with_eds(eds, "        identity: {vendor: 0x9A}\n");
  const std::string where = lab() + ":9:14: devices.master.axes[0].eds: ";
  EXPECT_EQ(refusal(cfg), where + "master axis 0 uses 0x606C:00 (TPDO2 entry 1): found no such object in " + eds_path() +
                              ", expected it to exist\n" + where + "master axis 0 identity.vendor is 0x0000009A but " +
                              parsed_.where(parsed_.device_info.line) +
                              ": [DeviceInfo] states 0x000000FB, expected the same (the EDS of another drive?)");
}

TEST_F(EdsCheck, AnEdsThatDoesNotExistIsNamed) {
  const auto cfg = parse_teleopd_config(config_text("        eds: nowhere.eds\n"), lab());
  const std::string message = refusal(cfg);
  EXPECT_EQ(message.rfind(lab() + ":9:14: devices.master.axes[0].eds: found an EDS that cannot be used (", 0), 0U)
      << message;
  EXPECT_NE(message.find("nowhere.eds"), std::string::npos) << message;
}

}  // namespace
}  // namespace teleop::config
