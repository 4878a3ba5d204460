#pragma once
// What an emulated drive is (identity) and how it departs from the textbook (quirks): the knobs of
// the `sim.drives` section of a configuration, plain data that config/ owns (it reads them) and
// the emulator acts on (vcan-sim: teleop/sim/drive_quirks.hpp). Header only.
#include <cstdint>
#include <optional>
#include <string>

namespace teleop::config {

// 0x1018 identity (CiA 301). The emulator's defaults: no registered vendor (0), product 0x402,
// revision 1.0, serial = node id.
struct DriveIdentity {
  std::uint32_t vendor = 0x0000'0000;
  std::uint32_t product = 0x0000'0402;
  std::uint32_t revision = 0x0001'0000;
  std::optional<std::uint32_t> serial;  // none: the node id
  bool operator==(const DriveIdentity&) const = default;
};

// Behaviours of real drives (issue 12), each off by default. The statusword bits are those of
// CiA 402 table 30; "while enabled" means in operation enabled.
struct DriveQuirks {
  bool warning_toggle = false;     // bit 7 (warning) toggles every 64 SYNCs, in every state
  bool manufacturer_bits = false;  // bits 14, 15 set; bit 8 toggles every 32 SYNCs
  bool target_reached = false;     // bit 10 set while enabled (CST: the torque is reached)
  bool internal_limit = false;     // bit 11 set while enabled (a current limit acts); without the
                                   // quirk only while 0x6072 clamps the target torque
  std::uint32_t slow_transitions_ms = 0;  // a commanded state change shows this much later
  std::uint16_t fault_at_power_on = 0;    // != 0: in fault from power-on, 0x603F = this code...
  bool fault_clearable = false;           // ...and a fault reset clears it (false: it stays)
  bool remote_clear = false;              // bit 9 clear: the controlword is ignored
  bool voltage_missing = false;           // STO low: bit 4 clear, shutdown refused
  std::uint32_t late_boot_ms = 0;         // the boot-up message comes this much after power-on
  bool no_cst = false;                    // 0x6502 without bit 9; 0x6060 = 10 refused
  // The drive compensates friction itself: while enabled it adds this much (per mille of the
  // rated torque) in the direction of its velocity actual, drives it into the motor and reports it
  // in torque actual (0x6077): energy teleopd does not book.
  std::uint16_t friction_compensation_per_mille = 0;
  bool operator==(const DriveQuirks&) const = default;
};

// How long an emulated device takes to answer a SYNC (`response_us: {mean, jitter}`): each answer
// after mean + a uniform draw in [-jitter, +jitter] (seeded), never before the SYNC.
struct SimResponseTime {
  double mean_us = 0.0;
  double jitter_us = 0.0;
  bool operator==(const SimResponseTime&) const = default;
};

// `sim.bus`: the host's CAN adapter on the in-process timed buses (and in --virtual-time).
struct SimBusTiming {
  double adapter_tx_us = 0.0;  // send() to the frame ready for arbitration
  double adapter_rx_us = 0.0;  // end of frame to its receive timestamp
  SimResponseTime response;       // every emulated device's, unless its own entry says otherwise
  bool operator==(const SimBusTiming&) const = default;
};

// One `sim.drives` entry: which drive, what it is, its quirks.
struct SimDriveSettings {
  std::string bus;          // empty: the only bus with that node id
  int node = 0;             // 1..127
  DriveIdentity identity;
  DriveQuirks quirks;
  std::optional<SimResponseTime> response;  // none: sim.bus.response_us
  std::string where;        // "FILE:LINE" of the entry, for messages
  bool operator==(const SimDriveSettings&) const = default;
};

}  // namespace teleop::config
