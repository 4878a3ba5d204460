#pragma once
// Role master or slave (issue 14): this side's drives here, control::SideController, and the
// other side over a PeerLink: its records drained and this side's pushed each period
// (cycle_controller.hpp, docs/design.md "Roles"). What the orchestrator decides from the peer (the
// start held until it is heard, a stop on its silence or refusal) it reads from exchange().
#include <cstdint>

#include "teleop/control/side_controller.hpp"
#include "teleop/daemon/cycle_controller.hpp"
#include "teleop/daemon/cycle_totals.hpp"
#include "teleop/daemon/feedback_collector.hpp"
#include "teleop/daemon/peer_link.hpp"

namespace teleop::daemon {

// What one exchange with the peer found.
struct PeerExchange {
  bool heard = false;            // a state newer than any before
  bool refused = false;          // the link refused a peer since the last exchange
  std::int64_t silence_ns = 0;   // since the cycle that last heard the peer (after this exchange)
};

class SideCycle final : public CycleController {
 public:
  // Throws control::ParameterError (start-up boundary) on parameters the controller refuses.
  // Counts the records exchanged in `totals`; reads `clock`'s realtime_ns() for the records' times.
  SideCycle(control::Side side, const control::ControllerParameters& params, const control::ExchangeSettings& exchange,
            const Clock& clock, CycleTotals& totals);

  CycleStep step(control::Measurements& m) noexcept override;
  void after_send() noexcept override { push_records(); }
  void zero_torques() noexcept override { side_.zero_torques(); }
  // The positions' reference is kept (continuous for the peer); the estimators start over and
  // the station aligns again, so the reference never steps after a stop and enable.
  void restart() noexcept override { side_.restart(); }
  void request_engage(bool engage) noexcept override { side_.request_engage(engage); }
  control::StationState station_state() const noexcept override { return side_.station_state(); }
  void set_force_error(int joint, double error) noexcept override { side_.set_force_error(joint, error); }
  void apply_checked_retune(const control::ControllerParameters& params) noexcept override {
    side_.apply_checked_retune(params);
  }
  const control::EnergyBookkeeping& energy() const noexcept override { return side_.energy(); }
  double damping() const noexcept override { return side_.output().damping; }
  double torque_scale() const noexcept override { return side_.output().torque_scale; }

  // Not real-time: the link, set before the cycle runs and outliving it (not null).
  void set_link(PeerLink* link) noexcept;
  [[nodiscard]] PeerLink* link() const noexcept { return link_; }
  // Real-time, every cycle: drains the peer's records into the side controller. `running`: the
  // cycle is running or degraded (the longest silence is counted then).
  PeerExchange exchange(std::int64_t now_ns, bool running) noexcept;

  [[nodiscard]] const control::SideController& controller() const noexcept { return side_; }

 private:
  void push_records() noexcept;

  control::SideController side_;
  bool master_;
  int joints_;
  const Clock& clock_;
  CycleTotals& totals_;
  PeerLink* link_ = nullptr;
  drivers::StateMessage state_message_;  // the cycle's scratch records (no allocation)
  drivers::EnergyMessage energy_message_;
  control::StateRecord state_record_;
  control::SideMeasurements in_;
  std::int64_t last_heard_ns_ = 0;   // the cycle that last polled a record of the peer
  std::uint64_t refused_seen_ = 0;   // the link's refusals already acted on
  control::JointVector position_scale_;  // transparency.position_scale (fixed while running)
  control::JointVector slave_reference_;  // what the position error is taken from (step())
};

}  // namespace teleop::daemon
