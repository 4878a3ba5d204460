// The COB-ID rule that config's reader and the daemon's FeedbackCollector share
// (drivers/canopen/node_ids.hpp): which identifiers a node and the bus use, and which pair clashes.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <vector>

#include "teleop/drivers/canopen/node_ids.hpp"
#include "teleop/drivers/cia402/drive.hpp"
#include "teleop/drivers/force_sensor.hpp"

namespace teleop::drivers::canopen {
namespace {

std::vector<std::uint32_t> ids_of(std::span<const CobClaim> claims) {
  std::vector<std::uint32_t> ids;
  for (const auto& c : claims) ids.push_back(c.id);
  return ids;
}

TEST(CobClaims, ANodeUsesTwelveIdentifiersInReportOrder) {
  const auto claims = cob_claims_of_node(2, 7, 5, CobIds{});
  const std::vector<std::uint32_t> expected{0x085, 0x185, 0x205, 0x285, 0x305, 0x385,
                                            0x405, 0x485, 0x505, 0x605, 0x585, 0x705};
  EXPECT_EQ(ids_of(claims), expected);
  for (const auto& c : claims) {
    EXPECT_EQ(c.bus, 2u);
    EXPECT_EQ(c.owner, 7u);
    EXPECT_EQ(c.id, cob_id_of(c.object, 5, CobIds{}));
  }
  EXPECT_EQ(claims[1].object, CobObject::tpdo1);
  EXPECT_EQ(claims[2].object, CobObject::rpdo1);
  EXPECT_EQ(cob_object_name(claims[9].object), "SDO request");
  EXPECT_EQ(cob_object_name(claims[11].object), "heartbeat");
  const auto bus = cob_claims_of_bus(1, 0, CobIds{});
  EXPECT_EQ(ids_of(bus), (std::vector<std::uint32_t>{0x000, 0x080}));
  EXPECT_EQ(cob_object_name(bus[1].object), "SYNC");
  // A base too high gives an identifier beyond 11 bits, not a wrapped one.
  CobIds high;
  high.heartbeat_base = 0xFFFF;
  EXPECT_EQ(cob_id_of(CobObject::heartbeat, 127, high), 0xFFFFu + 127u);
}

// The clients act on a subset of their node's identifiers: the rule checks what they consume.
TEST(CobClaims, EveryIdAClientConsumesIsOneOfItsNodesClaims) {
  CobIds custom;
  custom.tpdo_base = {0x1C0, 0x2C0, 0x3C0, 0x4C0};
  custom.heartbeat_base = 0x740;
  for (const CobIds& ids : {CobIds{}, custom}) {
    cia402::DriveConfig drive;
    drive.node = 9;
    drive.name = "axis";
    drive.cob_ids = ids;
    const auto claims = ids_of(cob_claims_of_node(0, 0, 9, ids));
    const cia402::DriveClient client(drive);
    for (const std::uint16_t id : client.consumed_cob_ids()) {
      EXPECT_NE(std::find(claims.begin(), claims.end(), id), claims.end()) << id;
    }
    EXPECT_NE(std::find(claims.begin(), claims.end(), client.cyclic().rpdo1().cob_id), claims.end());
    ForceSensorConfig sensor;
    sensor.node = 9;
    sensor.cob_ids = ids;
    sensor.axes = 3;
    sensor.raw_type = ForceRawType::i32;
    sensor.first_tpdo = 3;
    const ForceSensorClient sensor_client(sensor);
    const auto consumed = sensor_client.consumed_cob_ids();
    for (std::size_t i = 0; i < consumed.count; ++i) {
      EXPECT_NE(std::find(claims.begin(), claims.end(), consumed.ids[i]), claims.end()) << consumed.ids[i];
    }
  }
}

TEST(CobClaims, TheFirstRepeatedIdOnOneBusWithTheClaimItRepeats) {
  EXPECT_FALSE(find_cob_clash({}));
  // The default bases: the bus's objects and every node 1..127 on one bus never meet.
  std::vector<CobClaim> full;
  const auto bus = cob_claims_of_bus(0, 0, CobIds{});
  full.insert(full.end(), bus.begin(), bus.end());
  for (int n = 1; n <= 127; ++n) {
    const auto node = cob_claims_of_node(0, static_cast<std::size_t>(n), static_cast<NodeId>(n), CobIds{});
    full.insert(full.end(), node.begin(), node.end());
  }
  EXPECT_FALSE(find_cob_clash(full));
  // One id on two buses is no clash; on one bus it is, whoever holds the two.
  const CobClaim claims[] = {{0, 0, CobObject::sync, 0x080},  {1, 1, CobObject::emcy, 0x081},
                             {0, 1, CobObject::emcy, 0x081},  {1, 2, CobObject::tpdo1, 0x181},
                             {1, 3, CobObject::heartbeat, 0x181}, {0, 2, CobObject::emcy, 0x080}};
  EXPECT_EQ(find_cob_clash(claims), (CobClash{3, 4}));
  // One owner's two objects on one id clash too (its TPDO1 on its RPDO1's).
  CobIds same;
  same.rpdo_base[0] = same.tpdo_base[0];
  const auto node = cob_claims_of_node(0, 1, 1, same);
  EXPECT_EQ(find_cob_clash(node), (CobClash{1, 2}));
  // A bus's SYNC on a node's EMCY: the earliest claim first.
  CobIds low;
  low.emcy_base = 0x07F;
  std::vector<CobClaim> mixed(bus.begin(), bus.end());
  const auto one = cob_claims_of_node(0, 1, 1, low);
  mixed.insert(mixed.end(), one.begin(), one.end());
  EXPECT_EQ(find_cob_clash(mixed), (CobClash{1, 2}));
  static_assert(!find_cob_clash(std::span<const CobClaim>(cob_claims_of_node(0, 1, 1, CobIds{}))));
}

}  // namespace
}  // namespace teleop::drivers::canopen
