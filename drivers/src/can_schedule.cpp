#include "teleop/drivers/can_schedule.hpp"

#include <algorithm>
#include <numeric>

#include "teleop/error.hpp"

namespace teleop::drivers {
namespace {

// Busy periods longer than this many periods count as unbounded (a load of 100 % or more, or
// so close to it that no deadline within a period could be met).
constexpr std::int64_t kHorizonPeriods = 64;

[[noreturn]] void refuse(const std::string& why) { throw Error(ErrorKind::parameter, "CAN schedule: " + why); }

// Arbitration order: the 11-bit base id first, then a standard frame before an extended one
// (its RTR beats the extended frame's recessive SRR), then the extended id's low 18 bits.
std::uint64_t priority_key(const ScheduledFrame& f) noexcept {
  if (!f.extended) return std::uint64_t{f.id & 0x7FFU} << 19U;
  return (std::uint64_t{(f.id >> 18U) & 0x7FFU} << 19U) | (std::uint64_t{1} << 18U) | (f.id & 0x3FFFFU);
}

std::int64_t floor_div(std::int64_t a, std::int64_t b) noexcept {
  const std::int64_t q = a / b;
  return (a % b != 0 && (a < 0) != (b < 0)) ? q - 1 : q;
}
std::int64_t ceil_div(std::int64_t a, std::int64_t b) noexcept { return -floor_div(-a, b); }

// Instances n of a frame (earliest release offset + nT, latest end end + nT) released before
// `before` and not finished by `after`.
std::int64_t instances_between(std::int64_t offset, std::int64_t end, std::int64_t after, std::int64_t before,
                               std::int64_t period) noexcept {
  const std::int64_t last = ceil_div(before - offset, period) - 1;
  const std::int64_t first = floor_div(after - end, period) + 1;
  return std::max<std::int64_t>(0, last - first + 1);
}

struct Analysis {
  const ScheduleInput& in;
  std::vector<std::size_t> order;  // highest priority first
  std::vector<std::int64_t> cost;  // C per frame
  std::vector<std::int64_t> end;   // latest end per frame, kNoBound while unknown
  std::int64_t bit = 0;

  [[nodiscard]] FrameResponse respond(std::size_t position) const {
    const std::int64_t period = in.period_ns, horizon = kHorizonPeriods * in.period_ns;
    const std::size_t m = order[position];
    const ScheduledFrame& f = in.frames[m];
    const std::int64_t earliest = f.offset_ns, latest = f.offset_ns + f.jitter_ns;
    FrameResponse r;
    r.transmission_ns = cost[m];
    // Blocking: one lower-priority frame that can start before m is queued and still be on the
    // wire after m's earliest release.
    for (std::size_t p = position + 1; p < order.size(); ++p) {
      const std::size_t j = order[p];
      const bool overlaps = end[j] == kNoBound ||
                            instances_between(in.frames[j].offset_ns, end[j], earliest, latest, period) > 0;
      if (overlaps) r.blocking_ns = std::max(r.blocking_ns, cost[j]);
    }
    // Davis's level-m busy period (offsets ignored: an upper bound), for how many instances to check.
    std::int64_t load = 0;
    for (std::size_t p = 0; p <= position; ++p) load += cost[order[p]];
    if (load >= period) return r;  // no bound
    std::int64_t busy = r.blocking_ns + load;
    for (;;) {
      std::int64_t next = r.blocking_ns;
      for (std::size_t p = 0; p <= position; ++p) {
        const std::size_t k = order[p];
        next += ceil_div(busy + in.frames[k].jitter_ns, period) * cost[k];
      }
      if (next == busy) break;
      if (next > horizon) return r;
      busy = next;
    }
    r.instances = static_cast<int>(std::max<std::int64_t>(1, ceil_div(busy + f.jitter_ns, period)));
    std::int64_t worst = 0;
    for (int q = 0; q < r.instances; ++q) {
      const std::int64_t own = q * cost[m];
      std::int64_t w = r.blocking_ns + own;
      for (;;) {
        std::int64_t next = r.blocking_ns + own;
        for (std::size_t p = 0; p < position; ++p) {
          const std::size_t k = order[p];
          if (end[k] == kNoBound) return FrameResponse{.transmission_ns = cost[m], .blocking_ns = r.blocking_ns};
          next += instances_between(in.frames[k].offset_ns, end[k], earliest, latest + w + bit, period) * cost[k];
        }
        if (next == w) break;
        if (next > horizon) return FrameResponse{.transmission_ns = cost[m], .blocking_ns = r.blocking_ns};
        w = next;
      }
      const std::int64_t finish = latest + w + cost[m] - q * period;
      if (q == 0 || finish > worst) {
        worst = finish;
        r.interference_ns = w - r.blocking_ns;
      }
    }
    r.latest_end_ns = worst;
    return r;
  }
};

}  // namespace

std::int64_t bit_time_ns(std::uint32_t bitrate) noexcept {
  return bitrate == 0 ? 0 : (std::int64_t{1'000'000'000} + bitrate - 1) / bitrate;
}

std::vector<FrameResponse> analyse_can_schedule(const ScheduleInput& input) {
  if (input.bitrate == 0) refuse("bitrate is 0");
  if (input.period_ns <= 0) refuse("period " + std::to_string(input.period_ns) + " ns is not positive");
  const std::size_t n = input.frames.size();
  Analysis a{input, std::vector<std::size_t>(n), std::vector<std::int64_t>(n), std::vector<std::int64_t>(n, kNoBound),
             bit_time_ns(input.bitrate)};
  for (std::size_t i = 0; i < n; ++i) {
    const ScheduledFrame& f = input.frames[i];
    if (f.bits == 0) refuse(f.label + ": a frame of 0 bits");
    if (f.offset_ns < 0 || f.jitter_ns < 0) refuse(f.label + ": negative release offset or jitter");
    a.cost[i] = std::int64_t{f.bits} * a.bit;
  }
  std::iota(a.order.begin(), a.order.end(), std::size_t{0});
  std::stable_sort(a.order.begin(), a.order.end(), [&](std::size_t x, std::size_t y) {
    return priority_key(input.frames[x]) < priority_key(input.frames[y]);
  });
  for (std::size_t p = 1; p < n; ++p) {
    const ScheduledFrame &x = input.frames[a.order[p - 1]], &y = input.frames[a.order[p]];
    if (priority_key(x) == priority_key(y)) refuse(x.label + " and " + y.label + " share an identifier");
  }
  std::vector<FrameResponse> out(n);
  // From the earliest end each frame's worst case can have (latest release + its own time) up to
  // the least fixed point: each pass uses the last pass's ends of the lower-priority frames
  // (blocking) and this pass's of the higher ones (interference). The ends only grow.
  for (std::size_t i = 0; i < n; ++i) a.end[i] = input.frames[i].offset_ns + input.frames[i].jitter_ns + a.cost[i];
  constexpr std::size_t kMaxPasses = 64;
  for (std::size_t pass = 0;; ++pass) {
    bool changed = false;
    for (std::size_t p = 0; p < n; ++p) {
      const std::size_t m = a.order[p];
      out[m] = a.respond(p);
      changed = changed || out[m].latest_end_ns != a.end[m];
      a.end[m] = out[m].latest_end_ns;
    }
    if (!changed) break;
    if (pass == kMaxPasses) {  // no fixed point in sight: no bound claimed
      for (auto& r : out) r.latest_end_ns = kNoBound;
      break;
    }
  }
  return out;
}

}  // namespace teleop::drivers
