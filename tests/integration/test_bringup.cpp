// teleopd's bring-up tools (daemon/include/teleop/daemon/bringup.hpp) on the in-process emulator
// of paper-sim.yaml: SDO round trips on one emulator (the CLI starts a new one per call), the
// value types, the fit of a configured axis, and the instance lock.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "teleop/daemon/bringup.hpp"
#include "teleop/daemon/instance_lock.hpp"
#include "teleop/drivers/canopen/objects.hpp"
#include "teleop/error.hpp"
#include "teleop/sim/drive_node.hpp"
#include "teleop/sim/object_dictionary.hpp"

namespace {

using namespace teleop;
namespace object = drivers::canopen::object;
using drivers::canopen::SdoClient;

const std::string kPaperSim = TELEOP_SOURCE_DIR "/config/examples/paper-sim.yaml";

std::vector<std::uint8_t> bytes(std::initializer_list<int> list) {
  std::vector<std::uint8_t> out;
  for (const int b : list) out.push_back(static_cast<std::uint8_t>(b));
  return out;
}

TEST(Bringup, SdoWriteThenReadRoundTripsOnTheEmulator) {
  const auto config = config::load_teleopd_config(kPaperSim);
  auto buses = daemon::ToolBuses::open_config(config, "");
  ASSERT_EQ(buses->size(), 1U);
  daemon::ToolBus& bus = buses->bus(0);
  SdoClient client(2);
  const auto before = daemon::sdo_upload(bus, client, object::max_torque, 0);
  ASSERT_TRUE(before.result.ok()) << describe(before.result);
  EXPECT_EQ(before.data, bytes({0xFF, 0x7F}));  // the emulator's power-on 0x6072
  const auto written = daemon::sdo_download(bus, client, object::max_torque, 0, bytes({0xF4, 0x01}));
  ASSERT_TRUE(written.result.ok()) << describe(written.result);
  const auto after = daemon::sdo_upload(bus, client, object::max_torque, 0);
  ASSERT_TRUE(after.result.ok());
  EXPECT_EQ(after.data, bytes({0xF4, 0x01}));  // 500
  // The control: a refused write (4 bytes to a 2-byte object) changes nothing.
  const auto refused = daemon::sdo_download(bus, client, object::max_torque, 0, bytes({1, 0, 0, 0}));
  EXPECT_EQ(refused.result.status, drivers::canopen::SdoStatus::aborted);
  EXPECT_EQ(refused.result.abort_code, drivers::canopen::sdo_abort::length_too_high);
  EXPECT_EQ(daemon::sdo_upload(bus, client, object::max_torque, 0).data, bytes({0xF4, 0x01}));
}

TEST(Bringup, SegmentedTransfersBothWays) {
  const auto config = config::load_teleopd_config(kPaperSim);
  auto buses = daemon::ToolBuses::open_config(config, "sim0");
  SdoClient client(1);
  const auto name = daemon::sdo_upload(buses->bus(0), client, object::device_name, 0);
  ASSERT_TRUE(name.result.ok()) << describe(name.result);
  EXPECT_TRUE(name.result.segmented);
  EXPECT_EQ(std::string(name.data.begin(), name.data.end()), "teleop emulated CiA 402 drive");
  // A segmented download is answered at its initiate: 0x1008 is const.
  const std::string text = "a name longer than four bytes";
  const auto write = daemon::sdo_download(buses->bus(0), client, object::device_name, 0,
                                          std::vector<std::uint8_t>(text.begin(), text.end()));
  EXPECT_TRUE(write.result.segmented);
  EXPECT_EQ(write.result.abort_code, drivers::canopen::sdo_abort::read_only);
  // The emulator's writable label (0x2002): a segmented download, read back segmented.
  const std::vector<std::uint8_t> label(text.begin(), text.end());
  const auto empty = daemon::sdo_upload(buses->bus(0), client, sim::kUserLabelIndex, 0);
  ASSERT_TRUE(empty.result.ok()) << describe(empty.result);
  EXPECT_TRUE(empty.data.empty());  // power-on: no label
  const auto stored = daemon::sdo_download(buses->bus(0), client, sim::kUserLabelIndex, 0, label);
  ASSERT_TRUE(stored.result.ok()) << describe(stored.result);
  EXPECT_TRUE(stored.result.segmented);
  const auto back = daemon::sdo_upload(buses->bus(0), client, sim::kUserLabelIndex, 0);
  ASSERT_TRUE(back.result.ok()) << describe(back.result);
  EXPECT_TRUE(back.result.segmented);
  EXPECT_EQ(back.data, label);
  // The control: one byte more than the node holds is refused at the initiate, the label stays.
  const std::vector<std::uint8_t> too_long(sim::DriveNode::kMaxValueBytes + 1, 'x');
  EXPECT_EQ(daemon::sdo_download(buses->bus(0), client, sim::kUserLabelIndex, 0, too_long).result.abort_code,
            drivers::canopen::sdo_abort::length_too_high);
  EXPECT_EQ(daemon::sdo_upload(buses->bus(0), client, sim::kUserLabelIndex, 0).data, label);
}

TEST(Bringup, ValueTypes) {
  const auto type = [](const char* name) { return *daemon::find_sdo_value_type(name); };
  EXPECT_EQ(daemon::encode_sdo_value(type("i16"), "-2"), bytes({0xFE, 0xFF}));
  EXPECT_EQ(daemon::format_sdo_value(type("i16"), bytes({0xFE, 0xFF})), "-2");
  EXPECT_EQ(daemon::format_sdo_value(type("u16"), bytes({0xFE, 0xFF})), "65534");
  EXPECT_EQ(daemon::encode_sdo_value(type("u32"), "0xFB"), bytes({0xFB, 0, 0, 0}));
  EXPECT_EQ(daemon::encode_sdo_value(type("UNSIGNED8"), "255"), bytes({0xFF}));  // CiA 301's names too
  EXPECT_EQ(daemon::encode_sdo_value(type("hex"), "0102ab"), bytes({1, 2, 0xAB}));
  EXPECT_EQ(daemon::format_sdo_value(type("hex"), bytes({1, 2, 0xAB})), "0102AB");
  EXPECT_EQ(daemon::format_sdo_value(type("str"), bytes({'a', '"', '\\', 1, 0, 'x'})), "\"a\\\"\\\\\\x01\"");
  EXPECT_FALSE(daemon::find_sdo_value_type("float"));
  try {
    (void)daemon::encode_sdo_value(type("u8"), "256");
    FAIL() << "256 accepted as u8";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::usage);
    EXPECT_STREQ(e.what(), "VALUE: found '256', expected an integer of type u8 (0..255; decimal or 0x...)");
  }
  EXPECT_THROW((void)daemon::encode_sdo_value(type("hex"), "F"), Error);
  EXPECT_THROW((void)daemon::encode_sdo_value(type("hex"), "zz"), Error);
  EXPECT_THROW((void)daemon::format_sdo_value(type("u16"), bytes({1, 2, 3, 4})), Error);
  EXPECT_EQ(daemon::default_read_type(2).name, "u16");
  EXPECT_EQ(daemon::default_read_type(29).name, "hex");
}

class BringupFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("test_bringup." + std::to_string(::getpid()));
    std::filesystem::create_directories(dir_);
    ::setenv(daemon::kLockDirEnv, (dir_ / "locks").c_str(), 1);
  }
  void TearDown() override {
    ::unsetenv(daemon::kLockDirEnv);
    std::filesystem::remove_all(dir_);
  }
  // paper-sim.yaml with `text` replacing `from` (which must be in it).
  std::string config_with(const std::string& from, const std::string& text) {
    std::ifstream in(kPaperSim);
    std::stringstream all;
    all << in.rdbuf();
    std::string yaml = all.str();
    const auto at = yaml.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) yaml.replace(at, from.size(), text);
    const auto path = (dir_ / "config.yaml").string();
    std::ofstream(path) << yaml;
    return path;
  }
  std::filesystem::path dir_;
};

TEST_F(BringupFiles, ScanSaysWhetherTheConfiguredAxisFits) {
  // The slave axis expects vendor 0xFB; the emulated slave has vendor 0 (paper-sim's drives).
  const std::string path = config_with("- {bus: sim0, node: 2, ", "- {bus: sim0, node: 2, identity: {vendor: 0xFB}, ");
  std::ostringstream out, err;
  const std::vector<std::string> args{"--config", path};
  EXPECT_EQ(daemon::scan_command(args, out, err), 0) << err.str();
  EXPECT_NE(out.str().find("config: master axis 0: fits (CiA 402, cyclic synchronous torque (cst) supported, no "
                           "identity configured)"),
            std::string::npos)
      << out.str();
  EXPECT_NE(out.str().find("config: slave axis 0: does NOT fit: node 2 (slave axis 0): identity vendor (0x1018:01): "
                           "expected 0x000000FB, found 0x00000000"),
            std::string::npos)
      << out.str();
  EXPECT_NE(out.str().find("config: force sensor"), std::string::npos) << out.str();
}

TEST_F(BringupFiles, RefusedWhileARunHoldsTheBusNamingItsPid) {
  const std::string path = config_with("duration_s: 20", "duration_s: 20");
  const auto config = config::load_teleopd_config(path);
  const std::vector<std::string> read{"read", "--config", path, "--node", "2", "--index", "0x1000"};
  std::ostringstream out, err;
  {
    // The lock a run of this config takes (runner.cpp: lock_instance before any bus).
    const daemon::InstanceLock run = daemon::lock_instance(config.buses, path);
    try {
      (void)daemon::sdo_command(read, out, err);
      FAIL() << "sdo read went ahead while the bus was held: " << out.str();
    } catch (const daemon::InstanceLockError& e) {
      EXPECT_EQ(e.holder(), ::getpid());
      EXPECT_NE(std::string(e.what()).find("is already driven by teleopd pid " + std::to_string(::getpid())),
                std::string::npos)
          << e.what();
    }
    EXPECT_TRUE(out.str().empty()) << "it printed a result: " << out.str();
    const std::vector<std::string> scan{"--config", path};
    EXPECT_THROW((void)daemon::scan_command(scan, out, err), daemon::InstanceLockError);
  }
  // The control: once the run is gone, the same read goes through.
  EXPECT_EQ(daemon::sdo_command(read, out, err), 0) << err.str();
  EXPECT_EQ(out.str().rfind("read node=2 index=0x1000 sub=0 result=ok type=u32 value=131474 hex=0x00020192", 0), 0U)
      << out.str();
}

}  // namespace
