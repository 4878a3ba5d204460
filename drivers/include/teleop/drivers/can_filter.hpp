#pragma once
// Identifier filters with the kernel's CAN_RAW_FILTER semantics, so that a filter list means the
// same thing on a SocketCanBus (where the kernel applies it) and on a MemoryBus endpoint (where
// matches() applies it).
#include <cstdint>
#include <span>

#include "teleop/drivers/can_frame.hpp"

namespace teleop::drivers {

struct CanIdFilter {
  static constexpr std::uint32_t kStandardMask = 0x7FF;
  static constexpr std::uint32_t kExtendedMask = 0x1FFF'FFFF;

  std::uint32_t id = 0;
  std::uint32_t mask = kStandardMask;  // bits of `id` that must match
  bool extended = false;               // matches only 29-bit frames (else only 11-bit frames)
  bool inverted = false;               // accept the frames that do NOT match

  // One exact identifier.
  [[nodiscard]] static constexpr CanIdFilter exact(std::uint32_t can_id) noexcept {
    return {can_id, kStandardMask, false, false};
  }
  [[nodiscard]] static constexpr CanIdFilter exact_extended(std::uint32_t can_id) noexcept {
    return {can_id, kExtendedMask, true, false};
  }

  // Data and error frames alike: error frames are selected by an error-class mask, not by
  // these filters (as in the kernel), so callers test frame.error before calling this.
  [[nodiscard]] constexpr bool matches(const CanFrame& frame) const noexcept {
    const bool hit = frame.extended == extended && (frame.id & mask) == (id & mask);
    return hit != inverted;
  }
};

// A frame passes a filter list when any filter matches; an empty list passes everything
// (the kernel's default for a raw socket).
[[nodiscard]] constexpr bool passes(std::span<const CanIdFilter> filters,
                                    const CanFrame& frame) noexcept {
  if (filters.empty()) return true;
  for (const CanIdFilter& filter : filters) {
    if (filter.matches(frame)) return true;
  }
  return false;
}

}  // namespace teleop::drivers
