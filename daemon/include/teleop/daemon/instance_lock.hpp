#pragma once
// One teleopd per set of buses: a lock per CAN interface (and one for the "sim" buses of a
// configuration file), taken at start before any bus is touched. Two masters on one bus would
// both send SYNC and torques to the same drives; the second instance is refused instead:
//   teleopd: vcan0 is already driven by teleopd pid 1234 (lock /run/teleopd/vcan0.lock)
//
// The lock is flock(2) on DIR/<interface>.lock (DIR/sim:<hash>.lock for the sim buses of one
// config path), with the holder's pid written into the file for the message. The kernel
// releases a flock when its holder dies, so a file left by a killed process does not block a
// restart: the next instance takes the lock and writes its own pid.
//
// DIR is $TELEOPD_LOCK_DIR when set (tests, non-root runs), else /run/teleopd (the unit's
// RuntimeDirectory), created 0750 with group teleopd if missing. A run with only sim buses that
// cannot write there (not root, no TELEOPD_LOCK_DIR) falls back to $XDG_RUNTIME_DIR/teleopd;
// a run on CAN interfaces never falls back: every teleopd on the machine must meet in one place.
//
// NOT real-time: start-up only.
#include <sys/types.h>

#include <span>
#include <string>
#include <vector>

#include "teleop/config/teleopd_config.hpp"
#include "teleop/error.hpp"

namespace teleop::daemon {

inline constexpr const char* kDefaultLockDir = "/run/teleopd";
inline constexpr const char* kLockDirEnv = "TELEOPD_LOCK_DIR";

// What one lock guards.
struct LockTarget {
  std::string name;  // for the message: "vcan0", or "sim (/abs/path/config.yaml)"
  std::string file;  // the file name in the lock directory
  bool operator==(const LockTarget&) const = default;
};

// One target per distinct CAN interface, in the configuration's order, and one for all the sim
// buses (keyed by the canonical path of `config_path`, so "./a.yaml" and "/x/a.yaml" meet).
[[nodiscard]] std::vector<LockTarget> lock_targets(std::span<const config::BusConfig> buses,
                                                   const std::string& config_path);

// Another live process holds a lock. what() is "NAME is already driven by teleopd pid N (lock
// FILE)" (pid unknown: "by another teleopd"). A teleop::Error of kind system.
class InstanceLockError : public Error {
 public:
  InstanceLockError(const std::string& what, pid_t holder, std::string file)
      : Error(ErrorKind::system, what), holder_(holder), file_(std::move(file)) {}
  [[nodiscard]] pid_t holder() const noexcept { return holder_; }  // 0 when unknown
  [[nodiscard]] const std::string& file() const noexcept { return file_; }

 private:
  pid_t holder_;
  std::string file_;
};

class InstanceLock {
 public:
  // Takes every target's lock in `dir` (created if missing), or none. Throws InstanceLockError
  // when one is held by another process, teleop::Error (system) naming the path when the
  // directory or a file cannot be used.
  InstanceLock(const std::string& dir, std::span<const LockTarget> targets);
  ~InstanceLock();  // removes the files and releases the locks
  InstanceLock(InstanceLock&& other) noexcept;
  InstanceLock& operator=(InstanceLock&&) = delete;
  InstanceLock(const InstanceLock&) = delete;
  InstanceLock& operator=(const InstanceLock&) = delete;

  [[nodiscard]] const std::string& directory() const noexcept { return dir_; }
  [[nodiscard]] std::vector<std::string> files() const;

 private:
  void take(const LockTarget& target);
  void release() noexcept;
  struct Held {
    int fd;
    std::string path;
  };
  std::string dir_;
  std::vector<Held> held_;
};

// $TELEOPD_LOCK_DIR, else /run/teleopd.
[[nodiscard]] std::string lock_directory();

// The locks of a teleopd run (lock_targets in lock_directory(), with the sim-only fallback above).
[[nodiscard]] InstanceLock lock_instance(std::span<const config::BusConfig> buses, const std::string& config_path);

}  // namespace teleop::daemon
