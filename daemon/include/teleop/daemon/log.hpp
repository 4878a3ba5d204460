#pragma once
// Logging for teleopd's non-real-time threads: one line per call on stderr with the
// sd-daemon(3) priority prefix ("<6>teleopd: ..."), which journald turns into the entry's
// priority when stderr is connected to the journal (systemd's default for services).
//
// NOT real-time: formats into a stack buffer and makes one write(2) per line, so lines of
// different threads do not interleave. Never call it from the cycle: the cycle reports through
// the telemetry ring and the worker logs.
#include <cstdarg>
#include <string>
#include <string_view>

namespace teleop::daemon {

// sd-daemon.h SD_ERR .. SD_DEBUG.
enum class LogLevel : int { error = 3, warning = 4, notice = 5, info = 6, debug = 7 };

// The name after the prefix; "teleopd" unless changed. Call before other threads start.
void set_log_identifier(std::string_view identifier);

// printf-style; the line is cut at about 1 KiB. The newline is added.
void log_error(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
void log_warning(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
void log_notice(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
void log_info(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
void log_debug(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
void log_v(LogLevel level, const char* fmt, std::va_list args);

// The line log_v would write (with prefix and newline), for tests.
[[nodiscard]] std::string format_log_line(LogLevel level, const char* fmt, ...)
    __attribute__((format(printf, 2, 3)));

}  // namespace teleop::daemon
