#include "teleop/daemon/candump_writer.hpp"

#include <cerrno>
#include <ctime>
#include <system_error>
#include <utility>

namespace teleop::daemon {
namespace {

// linux/can.h values, spelled out so that this file does not need the kernel headers.
constexpr std::uint32_t kSffMask = 0x7FFU;
constexpr std::uint32_t kEffMask = 0x1FFFFFFFU;
constexpr std::uint32_t kErrFlag = 0x20000000U;

constexpr char kHex[] = "0123456789ABCDEF";

void append_hex(std::string& out, std::uint32_t value, int digits) {
  for (int shift = (digits - 1) * 4; shift >= 0; shift -= 4) out += kHex[(value >> shift) & 0xFU];
}

std::int64_t to_ns(const timespec& ts) {
  return std::int64_t{ts.tv_sec} * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace

std::int64_t CandumpWriter::current_realtime_offset_ns() noexcept {
  timespec mono{}, real{};
  clock_gettime(CLOCK_MONOTONIC, &mono);
  clock_gettime(CLOCK_REALTIME, &real);
  return to_ns(real) - to_ns(mono);
}

std::string CandumpWriter::format_frame(const drivers::CanFrame& f) {
  std::string s;
  s.reserve(24 + 2 * f.size);
  // Same order of tests as can-utils' snprintf_canframe: error, extended, standard.
  if (f.error) {
    append_hex(s, (f.id & kEffMask) | kErrFlag, 8);
  } else if (f.extended) {
    append_hex(s, f.id & kEffMask, 8);
  } else {
    append_hex(s, f.id & kSffMask, 3);
  }
  s += '#';
  const std::size_t max = f.fd ? drivers::CanFrame::kFdMaxData : drivers::CanFrame::kClassicMaxData;
  const std::size_t size = f.size <= max ? f.size : max;
  if (f.fd) {
    s += "#0";  // CAN FD: "##<flags>"; no BRS/ESI flags are modelled
  } else if (f.remote) {
    s += 'R';
    if (size > 0) s += kHex[size];  // the DLC of a remote request, as lib.c prints it
    return s;
  }
  for (std::size_t i = 0; i < size; ++i) {
    s += kHex[f.data[i] >> 4];
    s += kHex[f.data[i] & 0xFU];
  }
  return s;
}

std::string CandumpWriter::format_line(std::int64_t wall_ns, const std::string& interface,
                                       const drivers::CanFrame& frame) {
  // candump writes "(%010lu.%06lu)": zero-padded seconds and microseconds.
  std::int64_t us = wall_ns / 1000;
  if (us < 0) us = 0;
  char stamp[40];
  std::snprintf(stamp, sizeof stamp, "(%010lld.%06lld) ", static_cast<long long>(us / 1'000'000),
                static_cast<long long>(us % 1'000'000));
  std::string line = stamp;
  line += interface;
  line += ' ';
  line += format_frame(frame);
  line += '\n';
  return line;
}

CandumpWriter::CandumpWriter(const std::string& path, std::vector<std::string> interfaces)
    : CandumpWriter(path, std::move(interfaces), current_realtime_offset_ns()) {}

CandumpWriter::CandumpWriter(const std::string& path, std::vector<std::string> interfaces,
                             std::int64_t realtime_offset_ns)
    : path_(path), interfaces_(std::move(interfaces)), offset_ns_(realtime_offset_ns) {
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr)
    throw std::system_error(errno, std::generic_category(), "candump file " + path);
  std::setvbuf(file_, nullptr, _IOFBF, 64 * 1024);
}

CandumpWriter::~CandumpWriter() {
  if (file_ != nullptr) std::fclose(file_);
}

std::string CandumpWriter::interface_name(std::uint8_t bus) const {
  if (bus < interfaces_.size()) return interfaces_[bus];
  return "bus" + std::to_string(bus);
}

bool CandumpWriter::write(const CanLogRecord& record) {
  if (failed_) return false;
  const std::string line =
      format_line(record.timestamp_ns + offset_ns_, interface_name(record.bus), record.frame);
  if (std::fwrite(line.data(), 1, line.size(), file_) != line.size()) {
    failed_ = true;
    return false;
  }
  ++lines_;
  return true;
}

bool CandumpWriter::flush() {
  if (failed_) return false;
  if (std::fflush(file_) != 0) failed_ = true;
  return !failed_;
}

}  // namespace teleop::daemon
