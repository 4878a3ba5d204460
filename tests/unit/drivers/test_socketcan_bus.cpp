// SocketCanBus without kernel CAN: what can be checked on a development machine whose kernel
// has no PF_CAN (the opening errors, the filter checks, the filter semantics). The tests that
// need a real interface are in test_socketcan_vcan.cpp.
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <stdexcept>
#include <string>

#include "teleop/drivers/socketcan_bus.hpp"
#include "teleop/error.hpp"

namespace teleop::drivers {
namespace {

constexpr const char* kNoCanSupport =
    "socket(PF_CAN): address family not supported — the kernel has no CAN support "
    "(modprobe can can-raw)";

// True when this kernel can create a CAN_RAW socket at all.
bool kernel_has_can_raw() {
  const int fd = ::socket(PF_CAN, SOCK_RAW, 1 /* CAN_RAW */);
  if (fd < 0) return false;
  ::close(fd);
  return true;
}

// Opens `options` expecting failure; returns the CanError.
CanError open_failure(const SocketCanOptions& options) {
  try {
    SocketCanBus bus(options);
  } catch (const CanError& e) {
    return e;
  }
  ADD_FAILURE() << "opening '" << options.interface << "' unexpectedly succeeded";
  return CanError(options.interface, "(none)");
}

TEST(SocketCanBusOpen, AMissingInterfaceOrMissingCanSupportIsNamed) {
  SocketCanOptions options;
  options.interface = "nosuchcan7";
  const CanError error = open_failure(options);
  EXPECT_EQ(error.interface(), "nosuchcan7");
  if (!kernel_has_can_raw()) {
    // This development machine: the kernel has no PF_CAN.
    EXPECT_EQ(std::string(error.what()), std::string("nosuchcan7: ") + kNoCanSupport);
    EXPECT_EQ(error.system_error(), EAFNOSUPPORT);
  } else {
    EXPECT_TRUE(std::string(error.what()).starts_with("nosuchcan7: no such interface"))
        << error.what();
    EXPECT_EQ(error.system_error(), ENODEV);
  }
}

TEST(SocketCanBusOpen, ANonCanInterfaceIsRefused) {
  SocketCanOptions options;
  options.interface = "lo";
  const CanError error = open_failure(options);
  if (!kernel_has_can_raw()) {
    EXPECT_EQ(std::string(error.what()), std::string("lo: ") + kNoCanSupport);
  } else {
    EXPECT_EQ(std::string(error.what()), "lo: not a CAN interface (link type 772, CAN is 280)");
  }
}

TEST(SocketCanBusOpen, BadNamesAreRefusedBeforeAnySystemCall) {
  SocketCanOptions options;
  options.interface = "";
  EXPECT_STREQ(open_failure(options).what(), "(no interface): no interface name given");
  options.interface = "a-name-far-too-long-for-linux";
  EXPECT_STREQ(open_failure(options).what(),
               "a-name-far-too-long-for-linux: interface name longer than 15 characters");
}

TEST(SocketCanBusOpen, FiltersThatCannotBeValidAreRefused) {
  SocketCanOptions options;
  options.interface = "can0";
  options.filters = {CanIdFilter::exact(0x181), CanIdFilter::exact(0x800)};
  try {
    SocketCanBus bus(options);
    ADD_FAILURE() << "an 11-bit filter with id 0x800 was accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::parameter);
    EXPECT_STREQ(e.what(), "can0: CAN filter id 0x800 does not fit 11 bits (extended id?)");
  }

  options.filters.assign(513, CanIdFilter::exact(0x181));
  EXPECT_STREQ(open_failure(options).what(),
               "can0: 513 CAN filters, the kernel accepts at most 512");
}

TEST(SocketCanBusOpen, EachFailureIsExplained) {
  using Step = SocketCanStep;
  EXPECT_EQ(SocketCanBus::describe_open_error(Step::create_socket, EAFNOSUPPORT), kNoCanSupport);
  EXPECT_EQ(SocketCanBus::describe_open_error(Step::create_socket, EPROTONOSUPPORT),
            "socket(PF_CAN, SOCK_RAW, CAN_RAW): protocol not supported — the CAN_RAW protocol "
            "is missing (modprobe can-raw)");
  EXPECT_TRUE(SocketCanBus::describe_open_error(Step::find_interface, ENODEV)
                  .starts_with("no such interface"));
  EXPECT_EQ(SocketCanBus::describe_open_error(Step::check_type, 0), "not a CAN interface");
  EXPECT_TRUE(
      SocketCanBus::describe_open_error(Step::check_up, 0).starts_with("interface is down"));
  EXPECT_EQ(SocketCanBus::describe_open_error(Step::bind, ENETDOWN), "bind: interface is down");
  EXPECT_EQ(SocketCanBus::describe_open_error(Step::set_option, ENOMEM),
            "setsockopt: Cannot allocate memory");
}

TEST(CanError, NamesTheInterfaceFirst) {
  const CanError error("can1", "bus-off", EIO);
  EXPECT_STREQ(error.what(), "can1: bus-off");
  EXPECT_EQ(error.interface(), "can1");
  EXPECT_EQ(error.system_error(), EIO);
  const std::runtime_error& base = error;  // callers may catch the standard type
  EXPECT_STREQ(base.what(), "can1: bus-off");
}

// ---- filter semantics (shared by SocketCanBus and MemoryBus) ---------------------------------

CanFrame frame(std::uint32_t id, bool extended = false) {
  CanFrame f;
  f.id = id;
  f.extended = extended;
  return f;
}

TEST(CanIdFilter, ExactFiltersTellStandardFromExtended) {
  EXPECT_TRUE(CanIdFilter::exact(0x181).matches(frame(0x181)));
  EXPECT_FALSE(CanIdFilter::exact(0x181).matches(frame(0x182)));
  EXPECT_FALSE(CanIdFilter::exact(0x181).matches(frame(0x181, true)));
  EXPECT_TRUE(CanIdFilter::exact_extended(0x181).matches(frame(0x181, true)));
  EXPECT_FALSE(CanIdFilter::exact_extended(0x181).matches(frame(0x181)));
}

TEST(CanIdFilter, MasksSelectRangesAndInversionComplements) {
  const CanIdFilter all_tpdo1{0x180, 0x780};  // 0x180..0x1FF
  EXPECT_TRUE(all_tpdo1.matches(frame(0x181)));
  EXPECT_TRUE(all_tpdo1.matches(frame(0x1FF)));
  EXPECT_FALSE(all_tpdo1.matches(frame(0x200)));

  const CanIdFilter not_sync{0x080, CanIdFilter::kStandardMask, false, true};
  EXPECT_FALSE(not_sync.matches(frame(0x080)));
  EXPECT_TRUE(not_sync.matches(frame(0x081)));
  EXPECT_TRUE(not_sync.matches(frame(0x080, true)));  // as the kernel: the EFF bit differs too
}

TEST(CanIdFilter, AListPassesWhenAnyFilterMatchesAndAnEmptyListPassesAll) {
  const std::array<CanIdFilter, 2> filters{CanIdFilter::exact(0x181), CanIdFilter::exact(0x281)};
  EXPECT_TRUE(passes(filters, frame(0x281)));
  EXPECT_FALSE(passes(filters, frame(0x381)));
  EXPECT_TRUE(passes({}, frame(0x381)));
}

}  // namespace
}  // namespace teleop::drivers
