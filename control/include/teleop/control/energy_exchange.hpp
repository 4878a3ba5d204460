#pragma once
// Energy exchange between two tanks over a delayed, lossy channel: master and slave on two PCs,
// each side with its own tank (Franken, Misra, Stramigioli, "Bilateral telemanipulation with time
// delays: a two-layer approach combining passivity and transparency", IEEE T-RO 27(4), 2011;
// docs/design.md "Two tanks over a delayed channel"). Passivity holds whatever the delay because
// energy only ever moves as a quantum that has left one tank before it can enter the other:
//   sending:   the quantum is taken out of the sender's tank when it is sent, one record a period;
//   receiving: it is credited on arrival, once per sequence number. A duplicate, or a packet too
//              old for the dedupe window, adds nothing; a lost one is simply lost. Both only
//              ever remove energy from the pair, never add it.
// How much is sent is the policy's choice (ExchangeSettings): it steers energy towards the side
// that holds less, from the level the peer reports. That level is only a hint: a wrong, stale or
// lying one can make a side send too much or too little (transparency), never credit anything.
// Real-time parts are noexcept and allocation-free.
#include <array>
#include <cstdint>
#include <string>

#include "teleop/control/passivity_layer.hpp"

namespace teleop::control {

// One record of the energy channel.
struct EnergyRecord {
  std::uint64_t sequence = 0;  // per sender, +1 a period from ExchangeSettings::first_sequence
  double quantum_J = 0.0;      // taken out of the sender's tank when sent, >= 0
  // Hints for the peer's policy, never credited. The sender's tank after this quantum left it,
  // with every record of the peer's up to `acknowledged` credited (or lost) in it:
  double sender_tank_J = 0.0;
  // The peer's records the sender has seen: the highest sequence seen + 1; 0 = none yet.
  std::uint64_t acknowledged = 0;
};

// How much a side sends (T-RO 2011 leaves the policy to the designer; its idea is that energy
// enters where the user or friction give it and must reach the side that needs it). Energy flows
// downhill: each period a side sends
//   send_fraction · max(0, H_self − H_peer) / 2,
// H_peer being the peer's last reported level plus what this side sent since the record the
// peer acknowledged in it (in flight, or lost: the next reports show which). The difference of
// the two levels then decays with a time constant of period / send_fraction (20 ms at 1 kHz and
// 0.05) on a link much faster than that; on a slower one the reports are older and the flow
// follows them later. Without a report from the peer nothing is sent.
struct ExchangeSettings {
  double send_fraction = 0.05;  // per period, in [0, 1]
  // The sequence of this side's first state and energy records. teleopd starts at its start time
  // in microseconds (CLOCK_REALTIME): one record a period is far slower than the clock, so a
  // restarted process numbers above everything its predecessor sent, and the peer's receivers
  // take it as new instead of old (its old duplicates stay old).
  std::uint64_t first_sequence = 0;
  void validate(const std::string& where) const;
};

// What the newest of the peer's records (by sequence) said about the peer; see EnergyRecord.
struct PeerReport {
  bool heard = false;
  std::uint64_t sequence = 0;
  double tank_J = 0.0;
  std::uint64_t acknowledged = 0;
};

// Once per sequence number: the highest sequence seen and a bitmask of the kWindow below it
// (bit d: highest - d seen). A record newer than the highest moves the window; one inside it is
// credited if its bit is clear; one older than the window is dropped (it may be a duplicate of a
// record forgotten by now; dropping energy is safe). Fixed size, no allocation.
class EnergyReceiver {
 public:
  static constexpr std::uint64_t kWindow = 64;

  // Real-time. Credits the record's quantum to the tank if its sequence number is new; returns
  // what was credited (0 for a duplicate, a too-old record, or a quantum not finite and > 0).
  // A record that moves the window is also the newest report of the peer's level (if finite
  // and >= 0).
  double receive(const EnergyRecord& record, PassivityLayer& tank) noexcept;
  // Just the dedupe: true the first time a sequence number is seen within the window.
  [[nodiscard]] bool admit(std::uint64_t sequence) noexcept;
  // For this side's records: the highest sequence seen + 1, 0 before the first.
  [[nodiscard]] std::uint64_t acknowledged() const noexcept { return seen_any_ ? highest_ + 1 : 0; }
  [[nodiscard]] const PeerReport& report() const noexcept { return report_; }

  struct Counts {
    long credited = 0;
    long duplicates = 0;
    long too_old = 0;
    long invalid = 0;  // admitted, but a quantum not finite and >= 0
  };
  [[nodiscard]] const Counts& counts() const noexcept { return counts_; }

 private:
  bool seen_any_ = false;
  std::uint64_t highest_ = 0;
  std::uint64_t mask_ = 0;
  PeerReport report_;
  Counts counts_;
};

class EnergySender {
 public:
  // Periods of sending remembered to count what is in flight: 1 s at 1 kHz. An acknowledgement
  // older than that counts everything remembered as in flight.
  static constexpr std::uint64_t kHistory = 1024;

  explicit EnergySender(const ExchangeSettings& settings);  // validated here

  // Real-time, once a period after the tank's step: the quantum the policy asks from the peer's
  // report in `peer` (the receiver of the peer's records, which also acknowledges them), as much
  // of it as the tank can spare (PassivityLayer::take_to_send), taken out now. Always a record,
  // also of 0 J, so that the receiver sees the sequence go on.
  [[nodiscard]] EnergyRecord send(PassivityLayer& tank, const EnergyReceiver& peer) noexcept;
  // The peer's level as this side reckons it: its report plus what is in flight towards it
  // since the record it acknowledged; 0 before a report.
  [[nodiscard]] double peer_estimate(const PeerReport& report) const noexcept;
  [[nodiscard]] const ExchangeSettings& settings() const noexcept { return settings_; }

 private:
  ExchangeSettings settings_;
  std::uint64_t next_sequence_ = 0;
  double sent_total_ = 0.0;
  std::array<double, kHistory> sent_through_{};  // [s % kHistory]: sent_total_ after record s
};

}  // namespace teleop::control
