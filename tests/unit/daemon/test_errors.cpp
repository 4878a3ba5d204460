// Every error the project throws is a teleop::Error whose kind says what failed (teleop/error.hpp).
#include <gtest/gtest.h>

#include <cerrno>
#include <exception>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "teleop/config/config_error.hpp"
#include "teleop/control/parameter_error.hpp"
#include "teleop/daemon/control_client.hpp"
#include "teleop/drivers/can_error.hpp"
#include "teleop/drivers/cia402/units.hpp"
#include "teleop/error.hpp"

namespace teleop {
namespace {

// Thrown as its own type, caught as teleop::Error and as std::exception, with its kind and message.
template <typename E>
void expect_kind_and_message(const E& thrown, ErrorKind kind, const std::string& message) {
  static_assert(std::is_base_of_v<Error, E> && std::is_base_of_v<std::runtime_error, E>);
  try {
    throw thrown;
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), kind) << error_kind_name(e.kind());
    EXPECT_EQ(std::string(e.what()), message);
  }
  try {
    throw thrown;
  } catch (const std::exception& e) {
    EXPECT_EQ(std::string(e.what()), message);
  }
}

TEST(Error, EachTypeIsATeleopErrorWithItsKind) {
  expect_kind_and_message(Error(ErrorKind::protocol, "bad reply"), ErrorKind::protocol, "bad reply");
  expect_kind_and_message(control::ParameterError("tank.h_d = -1: expected a number >= 0"),
                          ErrorKind::parameter, "tank.h_d = -1: expected a number >= 0");
  expect_kind_and_message(config::ConfigError("a.yaml:3:5: rate_hz: found 0"),
                          ErrorKind::configuration, "a.yaml:3:5: rate_hz: found 0");
  expect_kind_and_message(drivers::CanError("can0", "no such interface", ENODEV), ErrorKind::can,
                          "can0: no such interface");
  expect_kind_and_message(
      daemon::ControlClientError(daemon::ControlClientError::Stage::connect, ECONNREFUSED, "refused"),
      ErrorKind::system, "refused");
}

TEST(Error, TheTypesKeepTheirOwnFields) {
  const drivers::CanError can("can1", "bus-off", EIO);
  EXPECT_EQ(can.interface(), "can1");
  EXPECT_EQ(can.system_error(), EIO);
  const daemon::ControlClientError client(daemon::ControlClientError::Stage::receive, ETIMEDOUT,
                                          "no reply within 5000 ms");
  EXPECT_EQ(client.stage(), daemon::ControlClientError::Stage::receive);
  EXPECT_EQ(client.error(), ETIMEDOUT);
}

TEST(Error, ControlChecksThrowParameterErrors) {
  try {
    control::require_positive("passivity.tank.initial", 0.0);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::parameter);
    EXPECT_NE(std::string(e.what()).find("passivity.tank.initial = 0"), std::string::npos) << e.what();
  }
}

TEST(Error, DriversRefuseSettingsWithParameterErrors) {
  drivers::cia402::AxisUnits units;
  units.counts_per_unit = 0;
  try {
    const drivers::cia402::UnitConverter converter(units);
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::parameter);
    EXPECT_EQ(std::string(e.what()).rfind("axis units: counts_per_unit = ", 0), 0u) << e.what();
  }
}

TEST(Error, AMalformedReplyIsAProtocolError) {
  try {
    (void)daemon::parse_response("{\"message\":\"x\"}");
    FAIL() << "no exception";
  } catch (const Error& e) {
    EXPECT_EQ(e.kind(), ErrorKind::protocol);
    EXPECT_STREQ(e.what(), "malformed response: no \"ok\" field");
  }
}

TEST(Error, KindsHaveNames) {
  EXPECT_STREQ(error_kind_name(ErrorKind::parameter), "parameter");
  EXPECT_STREQ(error_kind_name(ErrorKind::configuration), "configuration");
  EXPECT_STREQ(error_kind_name(ErrorKind::can), "can");
  EXPECT_STREQ(error_kind_name(ErrorKind::protocol), "protocol");
  EXPECT_STREQ(error_kind_name(ErrorKind::usage), "usage");
  EXPECT_STREQ(error_kind_name(ErrorKind::system), "system");
}

}  // namespace
}  // namespace teleop
