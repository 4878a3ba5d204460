#pragma once
// CiA 402 drive client: start-up, enable, shutdown, quick stop and fault reset of one drive node as
// a non-blocking state machine driven by received frames and the current time, so that many drives
// start in parallel over one bus. The per-cycle PDO path is DrivePdo (cyclic.hpp), owned here.
//
// Driving it (start-up loop, once per period):  send SYNC → feed every received frame to
// on_frame() → send the frames poll() returns. While a sequence runs the client owns RPDO1 (it
// sends the controlword with zero torque); in operation_enabled the caller sends RPDO1 itself via
// cyclic().command_frame(controlword::enable_operation, torque).
//
// Start-up (docs/design.md "CAN profile"): NMT reset communication → boot-up → device check
// (check_device: 0x1000, 0x6502, 0x1018) → SDO configuration
// (0x6060 = CST, 0x1017 producer time, 0x1016:01 consumer time, optional default PDO mapping,
// RPDO1 deadline 0x1400:05, extra writes each read back) → NMT start → first statusword (fault → fault reset
// 0x00, 0x80) → controlword 0x06 → 0x07 → 0x0F, each step waiting for its statusword. Any failure stops in step `failed`
// with a Failure naming the step and the reason; failure_message() formats it.
//
// Its parts, each tested without frames: the configuration (drive_config.hpp), the start-up's SDO
// plan (boot_plan.hpp: make_boot_plan, check_boot_result), CiA 402's transition table
// (transitions.hpp: the controlwords), the steps, failures and their messages (failure.hpp,
// drivers/src/cia402_failure_text.cpp). This class is the sequencer: it walks the plan and the
// power state machine over time, on frames and the clock.
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "teleop/drivers/canopen/codec.hpp"
#include "teleop/drivers/canopen/emcy.hpp"
#include "teleop/drivers/canopen/heartbeat.hpp"
#include "teleop/drivers/canopen/sdo_client.hpp"
#include "teleop/drivers/cia402/boot_plan.hpp"
#include "teleop/drivers/cia402/cyclic.hpp"
#include "teleop/drivers/cia402/drive_config.hpp"
#include "teleop/drivers/cia402/failure.hpp"
#include "teleop/drivers/cia402/statusword.hpp"

namespace teleop::drivers::cia402 {

// What DriveClient::on_frame did with a frame.
enum class DriveFeed : std::uint8_t {
  not_for_us,  // another node's, or no service of this client
  taken,       // this node's heartbeat, EMCY, SDO response or TPDO, acted on
  rejected,    // on one of this node's ids, but malformed or not expected now (counted, ignored)
};

struct DriveClientCounters {
  std::uint64_t frames_ignored = 0;    // this node's ids, but nothing to do with them in this step
  std::uint64_t outbox_overflows = 0;  // must stay 0; a bug if not
  std::uint64_t emergencies = 0;       // EMCYs of this node with an error (error reset 0x0000 not counted)
};

class DriveClient {
 public:
  static constexpr std::size_t kMaxSdoWrites = cia402::kMaxSdoWrites;
  static constexpr std::size_t kMaxBootTransfers = cia402::kMaxBootTransfers;

  // Validates the configuration and makes its boot plan (make_boot_plan); throws a parameter Error
  // naming the node and the field.
  explicit DriveClient(DriveConfig config);

  // Sequences. Each returns false (and changes nothing) when not allowed in the current step.
  [[nodiscard]] bool begin_startup(std::int64_t now_ns) noexcept;   // from idle, stopped, failed
  [[nodiscard]] bool begin_enable(std::int64_t now_ns) noexcept;    // from disabled, quick_stopped
  [[nodiscard]] bool begin_shutdown(std::int64_t now_ns) noexcept;  // once NMT is started
  [[nodiscard]] bool begin_quick_stop(std::int64_t now_ns) noexcept;   // once NMT is started
  [[nodiscard]] bool begin_fault_reset(std::int64_t now_ns) noexcept;  // once NMT is started
  // Ends a start-up that has not reached NMT start yet (begin_shutdown and begin_quick_stop need
  // NMT started): NMT stop, then resting in stopped.
  [[nodiscard]] bool abort_startup(std::int64_t now_ns) noexcept;

  // Every received frame; frames for other nodes are ignored cheaply. Says what it did with it,
  // so that the caller can count the frames nobody took.
  DriveFeed on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept;
  // Once per period, after SYNC: checks timeouts and returns the frames to send now (valid until
  // the next call).
  [[nodiscard]] std::span<const CanFrame> poll(std::int64_t now_ns) noexcept;

  [[nodiscard]] DriveStep step() const noexcept { return step_; }
  [[nodiscard]] DriveSequence sequence() const noexcept { return sequence_; }
  // A sequence is running: the client owns RPDO1.
  [[nodiscard]] bool busy() const noexcept;
  [[nodiscard]] bool failed() const noexcept { return step_ == DriveStep::failed; }
  [[nodiscard]] const Failure& failure() const noexcept { return failure_; }
  // "node 3 (slave axis 0): SDO write 0x6060:00 = 10 refused: abort 0x06090030 value range of
  // parameter exceeded". Empty when not failed. Allocates: not for the cycle.
  [[nodiscard]] std::string failure_message() const;
  // The same text from a copy of the failure record, e.g. one taken on another thread.
  [[nodiscard]] static std::string describe_failure(const DriveConfig& config, const Failure& failure) {
    return failure_text(config, failure);
  }

  [[nodiscard]] DrivePdo& cyclic() noexcept { return pdo_; }
  [[nodiscard]] const DrivePdo& cyclic() const noexcept { return pdo_; }
  // The COB-IDs on_frame() acts on (everything else is not_for_us): heartbeat, EMCY, SDO response,
  // TPDO1, TPDO2, TPDO3, in that order. Taken from the codec's encoders and the PDO mappings the client
  // decodes with, so a receiver can route frames here by id (the daemon's FeedbackCollector).
  [[nodiscard]] std::array<std::uint16_t, 6> consumed_cob_ids() const noexcept {
    const auto id = [](const CanFrame& frame) { return static_cast<std::uint16_t>(frame.id); };
    const canopen::NodeId n = config_.node;
    const canopen::CobIds& ids = config_.cob_ids;
    return {id(canopen::encode_heartbeat({n, canopen::NmtState::operational}, ids)),
            id(canopen::encode_emcy({n}, ids)),
            id(canopen::encode_sdo({canopen::SdoKind::download_response, n}, false, ids)),
            pdo_.tpdo1().cob_id, pdo_.tpdo2().cob_id, pdo_.tpdo3().cob_id};
  }
  // What the start-up read of the drive (check_device); valid once the configuration step began
  // its writes. describe_identity() formats it with its warnings for the log.
  [[nodiscard]] const DeviceIdentity& identity() const noexcept { return identity_; }
  // identity_text() (failure.hpp).
  [[nodiscard]] static std::string describe_identity(const DriveConfig& config,
                                                     const DeviceIdentity& identity) {
    return identity_text(config, identity);
  }
  [[nodiscard]] const DriveConfig& config() const noexcept { return config_; }
  // The start-up's SDO transfers, in order (make_boot_plan(config())).
  [[nodiscard]] const BootPlan& boot_plan() const noexcept { return boot_; }
  // The longest its start-up may take (cia402::startup_budget_ns of its config and plan).
  [[nodiscard]] std::int64_t startup_budget_ns() const noexcept {
    return cia402::startup_budget_ns(config_, boot_);
  }
  [[nodiscard]] const DriveClientCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] const canopen::SdoClient& sdo() const noexcept { return sdo_; }
  [[nodiscard]] std::optional<canopen::Emcy> last_emcy() const noexcept { return emcy_.last(); }

 private:
  void enter(DriveStep step, std::int64_t now_ns) noexcept;
  void fail(FailureReason reason, std::int64_t now_ns) noexcept;
  void fail_with_error_code(FailureReason reason, std::int64_t now_ns) noexcept;
  void queue(const CanFrame& frame) noexcept;
  void send_next_sdo(std::int64_t now_ns) noexcept;
  void on_boot_transfer_done(std::int64_t now_ns) noexcept;  // configure: an SDO transfer ended
  [[nodiscard]] FailureReason power_up_timeout_reason() const noexcept;
  [[nodiscard]] bool sdo_timed_out(std::int64_t now_ns) noexcept;
  void on_statusword(std::int64_t now_ns) noexcept;
  void on_heartbeat(const canopen::HeartbeatEvent& hb, std::int64_t now_ns) noexcept;
  void check_timeouts(std::int64_t now_ns) noexcept;
  [[nodiscard]] std::uint16_t step_controlword() const noexcept;

  DriveConfig config_;
  canopen::SdoClient sdo_;
  DrivePdo pdo_;
  canopen::HeartbeatConsumer heartbeat_;
  canopen::EmcyConsumer emcy_;
  BootPlan boot_;
  std::size_t next_sdo_ = 0;  // the transfer of boot_ in progress
  DeviceIdentity identity_{};
  bool reading_error_code_ = false;  // a fault in the start-up: 0x603F upload in progress, then fail
  FailureReason pending_failure_ = FailureReason::none;  // given once the 0x603F read ends
  std::optional<std::uint16_t> failure_error_code_;       // the 0x603F read, for the next fail()
  IdentityField failure_identity_field_ = IdentityField::vendor;
  std::int64_t heartbeat_timeout_ns_ = 0;

  DriveStep step_ = DriveStep::idle;
  DriveSequence sequence_ = DriveSequence::none;
  std::int64_t step_started_ns_ = 0;
  std::uint32_t fault_resets_left_ = 0;
  bool fault_reset_edge_low_sent_ = false;  // 0x00 sent; 0x80 next gives the rising edge
  bool statusword_seen_in_step_ = false;
  bool nmt_started_ = false;     // NMT start sent and no NMT stop since: RPDOs are meaningful
  bool nmt_reset_sent_ = false;  // poll() has handed out the NMT reset of this start-up
  std::uint16_t last_controlword_ = 0;

  Failure failure_{};
  DriveClientCounters counters_{};

  static constexpr std::size_t kOutboxCapacity = 8;
  std::array<CanFrame, kOutboxCapacity> queued_{};
  std::size_t queued_count_ = 0;
  std::array<CanFrame, kOutboxCapacity> outgoing_{};
};

}  // namespace teleop::drivers::cia402
