#pragma once
// Force-sensor client: the slave's interaction force from one or more TPDOs of a sensor node.
// Each axis is a raw i16 or i32 (little-endian, packed in axis order over consecutive TPDOs
// starting at `first_tpdo`); SI value = raw × scale + offset. The constructor lays the TPDOs out
// as PDO mappings (tpdo()), decoded with the shared codec and encoded with it by the emulated
// sensor: one description of the frames. Construction validates and may throw; the per-cycle
// calls are noexcept and allocation-free.
#include <array>
#include <cstdint>

#include "teleop/drivers/canopen/codec.hpp"

namespace teleop::drivers {

enum class ForceRawType : std::uint8_t { i16, i32 };

struct ForceSensorConfig {
  static constexpr std::size_t kMaxAxes = 6;
  canopen::NodeId node = 0;
  canopen::CobIds cob_ids{};
  std::uint8_t axes = 1;  // 1..6
  ForceRawType raw_type = ForceRawType::i32;
  std::uint8_t first_tpdo = 1;  // 1..4; more axes continue on the next TPDOs
  std::array<double, kMaxAxes> scale{1, 1, 1, 1, 1, 1};  // SI (N or N·m) per raw count
  std::array<double, kMaxAxes> offset{};                 // SI, added after scaling
  bool operator==(const ForceSensorConfig&) const = default;
};

struct ForceSample {
  std::array<double, ForceSensorConfig::kMaxAxes> force{};  // SI, first `axes` entries valid
  std::array<std::int32_t, ForceSensorConfig::kMaxAxes> raw{};
  bool fresh = false;                       // every TPDO of the sensor arrived since begin_cycle()
  std::int64_t received_ns = 0;             // time of the last TPDO
};

// updated: a force TPDO decoded; state: the sensor's own heartbeat or boot-up (0x700 + node);
// malformed: on a force TPDO id, wrong size or flags (counted, ignored).
enum class ForceFeed : std::uint8_t { not_for_us, updated, malformed, state };

struct ForceSensorCounters {
  std::uint64_t frames = 0;
  std::uint64_t malformed = 0;  // right COB-ID, wrong size or flags
};

// The COB-IDs a ForceSensorClient acts on: a fixed-capacity list, iterable (safe to loop over the
// value an accessor returns).
struct ForceSensorCobIds {
  std::array<std::uint16_t, 5> ids{};  // heartbeat, then the TPDOs; first `count` valid
  std::size_t count = 0;
  [[nodiscard]] const std::uint16_t* begin() const noexcept { return ids.data(); }
  [[nodiscard]] const std::uint16_t* end() const noexcept { return ids.data() + count; }
};

class ForceSensorClient {
 public:
  // Throws a parameter Error naming the field when the configuration cannot work.
  explicit ForceSensorClient(const ForceSensorConfig& config);

  void begin_cycle() noexcept;
  [[nodiscard]] ForceFeed on_frame(const CanFrame& frame, std::int64_t now_ns) noexcept;

  [[nodiscard]] const ForceSample& sample() const noexcept { return sample_; }
  [[nodiscard]] const ForceSensorCounters& counters() const noexcept { return counters_; }
  [[nodiscard]] std::size_t frame_count() const noexcept { return frame_count_; }
  [[nodiscard]] std::uint16_t cob_id(std::size_t frame) const noexcept {
    return tpdos_[frame].cob_id;
  }
  // TPDO `frame` (0..frame_count() - 1): one signed entry of the raw width per axis it carries.
  [[nodiscard]] const canopen::PdoMapping& tpdo(std::size_t frame) const noexcept {
    return tpdos_[frame];
  }
  [[nodiscard]] const ForceSensorConfig& config() const noexcept { return config_; }
  // The COB-IDs on_frame() acts on (everything else is not_for_us): the sensor's heartbeat (from
  // the codec's encoder), then its TPDOs (tpdo()), so that a receiver can route frames here by id.
  [[nodiscard]] ForceSensorCobIds consumed_cob_ids() const noexcept {
    ForceSensorCobIds list;
    list.ids[list.count++] = static_cast<std::uint16_t>(
        canopen::encode_heartbeat({config_.node, canopen::NmtState::operational}, config_.cob_ids)
            .id);
    for (std::size_t i = 0; i < frame_count_; ++i) list.ids[list.count++] = tpdos_[i].cob_id;
    return list;
  }

 private:
  ForceSensorConfig config_;
  std::size_t axes_per_frame_;
  std::size_t frame_count_;
  std::array<canopen::PdoMapping, 4> tpdos_{};
  std::uint8_t received_mask_ = 0;  // frames seen this cycle
  ForceSample sample_{};
  ForceSensorCounters counters_{};
};

}  // namespace teleop::drivers
