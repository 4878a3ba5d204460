#include "teleop/daemon/log.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>

namespace teleop::daemon {
namespace {

char g_identifier[32] = "teleopd";

// Formats "<N>ident: message\n" into buf; returns the length (cut to fit).
std::size_t format_into(char* buf, std::size_t size, LogLevel level, const char* fmt,
                        std::va_list args) {
  int n = std::snprintf(buf, size, "<%d>%s: ", static_cast<int>(level), g_identifier);
  if (n < 0) return 0;
  auto len = static_cast<std::size_t>(n);
  if (len < size - 1) {
    const int m = std::vsnprintf(buf + len, size - len - 1, fmt, args);  // keep room for '\n'
    if (m > 0) len += std::min(static_cast<std::size_t>(m), size - len - 2);
  }
  if (len > size - 2) len = size - 2;
  buf[len++] = '\n';
  buf[len] = '\0';
  return len;
}

}  // namespace

void set_log_identifier(std::string_view identifier) {
  const std::size_t n = std::min(identifier.size(), sizeof g_identifier - 1);
  identifier.copy(g_identifier, n);
  g_identifier[n] = '\0';
}

void log_v(LogLevel level, const char* fmt, std::va_list args) {
  const int saved_errno = errno;  // so that log_error("...: %m") style callers keep errno
  char buf[1024];
  const std::size_t len = format_into(buf, sizeof buf, level, fmt, args);
  std::size_t done = 0;
  while (done < len) {
    const ssize_t w = ::write(STDERR_FILENO, buf + done, len - done);
    if (w < 0 && errno == EINTR) continue;
    if (w <= 0) break;  // nowhere to report a broken stderr
    done += static_cast<std::size_t>(w);
  }
  errno = saved_errno;
}

#define TELEOP_LOG_FN(name, level)  \
  void name(const char* fmt, ...) { \
    std::va_list args;              \
    va_start(args, fmt);            \
    log_v(level, fmt, args);        \
    va_end(args);                   \
  }
TELEOP_LOG_FN(log_error, LogLevel::error)
TELEOP_LOG_FN(log_warning, LogLevel::warning)
TELEOP_LOG_FN(log_notice, LogLevel::notice)
TELEOP_LOG_FN(log_info, LogLevel::info)
TELEOP_LOG_FN(log_debug, LogLevel::debug)
#undef TELEOP_LOG_FN

std::string format_log_line(LogLevel level, const char* fmt, ...) {
  char buf[1024];
  std::va_list args;
  va_start(args, fmt);
  const std::size_t len = format_into(buf, sizeof buf, level, fmt, args);
  va_end(args);
  return {buf, len};
}

}  // namespace teleop::daemon
