// LinkControl without kernel CAN: the refusals and the wording of failures. Controlling a real
// interface (state, counters, bitrate, restart) needs CAN hardware or at least vcan and
// CAP_NET_ADMIN, which this tier has not.
#include <gtest/gtest.h>

#include <cerrno>
#include <string>

#include "teleop/drivers/link_control.hpp"

namespace teleop::drivers {
namespace {

std::string construction_failure(const std::string& interface) {
  try {
    LinkControl link(interface);
  } catch (const CanError& e) {
    EXPECT_EQ(e.interface(), interface);
    return e.what();
  }
  ADD_FAILURE() << "LinkControl(\"" << interface << "\") did not throw";
  return {};
}

TEST(LinkControl, AMissingInterfaceIsNamed) {
  EXPECT_EQ(construction_failure("nosuchcan7"), "nosuchcan7: no such interface");
}

TEST(LinkControl, RefusesToControlANonCanInterface) {
  // The guard that keeps up()/down() away from lo or eth0 (libsocketcan would happily take
  // them down).
  EXPECT_EQ(construction_failure("lo"),
            "lo: not a CAN interface (link type 772, CAN is 280); refusing to control it");
}

TEST(LinkControl, RefusesBadNames) {
  EXPECT_EQ(construction_failure(""), "(no interface): no interface name given");
  EXPECT_EQ(construction_failure("sixteen-chars-xx"),
            "sixteen-chars-xx: interface name longer than 15 characters");
}

TEST(LinkControl, AMissingCapabilityIsNamedAsSuch) {
  const std::string text =
      LinkControl::describe_failure("setting the bitrate to 1000000 bit/s", EPERM);
  EXPECT_TRUE(text.starts_with("setting the bitrate to 1000000 bit/s: operation not permitted"))
      << text;
  EXPECT_NE(text.find("CAP_NET_ADMIN"), std::string::npos) << text;
}

TEST(LinkControl, OtherFailuresAreExplained) {
  EXPECT_EQ(LinkControl::describe_failure("restarting the controller", ENODEV),
            "restarting the controller: no such interface");
  EXPECT_EQ(LinkControl::describe_failure("setting the bitrate to 500000 bit/s", EBUSY),
            "setting the bitrate to 500000 bit/s: device busy — take the interface down first");
  EXPECT_TRUE(LinkControl::describe_failure("reading the bit timing", EOPNOTSUPP)
                  .starts_with("reading the bit timing: not supported by this interface"));
  EXPECT_TRUE(LinkControl::describe_failure("reading the CAN state", 0)
                  .starts_with("reading the CAN state: the driver did not report it"));
  EXPECT_EQ(LinkControl::describe_failure("taking the interface down", EIO),
            "taking the interface down: Input/output error");
}

TEST(LinkControl, StatesHaveTheirUsualNames) {
  EXPECT_EQ(to_string(LinkState::error_active), "error-active");
  EXPECT_EQ(to_string(LinkState::error_warning), "error-warning");
  EXPECT_EQ(to_string(LinkState::error_passive), "error-passive");
  EXPECT_EQ(to_string(LinkState::bus_off), "bus-off");
  EXPECT_EQ(to_string(LinkState::stopped), "stopped");
  EXPECT_EQ(to_string(LinkState::sleeping), "sleeping");
}

}  // namespace
}  // namespace teleop::drivers
