#pragma once
// CAN log in can-utils' candump log format (`candump -L`, replayable with `canplayer -I`):
//
//   (1699999999.123456) can0 123#DEADBEEF      11-bit id: 3 hex digits
//   (1699999999.123456) can0 12345678#01       29-bit id: 8 hex digits
//   (1699999999.123456) can0 123#R             remote request (123#R5: RTR with DLC 5)
//   (1699999999.123456) can0 20000004#0004000000000000   error frame: CAN_ERR_FLAG in the id
//   (1699999999.123456) can0 123#              no data
//
// Uppercase hex, no separators, as can-utils' lib.c writes it. Direction (TX/RX) is not part of
// the format and is not written. The timestamp is wall-clock time: CanLogRecord::timestamp_ns
// is CLOCK_MONOTONIC, mapped with an offset (CLOCK_REALTIME − CLOCK_MONOTONIC) taken once when
// the writer is created, so a clock step during the run does not reorder the log.
// NOT real-time: runs on the telemetry thread.
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "teleop/daemon/telemetry.hpp"

namespace teleop::daemon {

class CandumpWriter {
 public:
  // `interfaces[i]` names bus index i in the log (e.g. {"can0", "can1"}); an index without a
  // name is written as "bus<i>" so that it stands out in canplayer's interface assignment.
  // Opens (truncates) `path`; throws std::system_error naming the path.
  CandumpWriter(const std::string& path, std::vector<std::string> interfaces);
  // Same with an explicit monotonic→wall-clock offset (tests, replay).
  CandumpWriter(const std::string& path, std::vector<std::string> interfaces,
                std::int64_t realtime_offset_ns);
  ~CandumpWriter();
  CandumpWriter(const CandumpWriter&) = delete;
  CandumpWriter& operator=(const CandumpWriter&) = delete;

  // False once a write failed: the caller logs it once and drops the writer.
  [[nodiscard]] bool write(const CanLogRecord& record);
  [[nodiscard]] bool flush();
  [[nodiscard]] std::uint64_t lines() const noexcept { return lines_; }
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

  // CLOCK_REALTIME − CLOCK_MONOTONIC now, ns.
  [[nodiscard]] static std::int64_t current_realtime_offset_ns() noexcept;
  // "123#DEADBEEF" etc., without timestamp and interface.
  [[nodiscard]] static std::string format_frame(const drivers::CanFrame& frame);
  // The full line with '\n'.
  [[nodiscard]] static std::string format_line(std::int64_t wall_ns, const std::string& interface,
                                               const drivers::CanFrame& frame);

 private:
  [[nodiscard]] std::string interface_name(std::uint8_t bus) const;

  std::string path_;
  std::vector<std::string> interfaces_;
  std::int64_t offset_ns_;
  std::FILE* file_ = nullptr;
  std::uint64_t lines_ = 0;
  bool failed_ = false;
};

}  // namespace teleop::daemon
