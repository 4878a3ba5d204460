#include "teleop/daemon/instance_lock.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <system_error>
#include <thread>

#include "teleop/daemon/control_server.hpp"
#include "teleop/daemon/log.hpp"

namespace teleop::daemon {
namespace {

Error system_error(const std::string& path, const std::string& what, int err) {
  return Error(ErrorKind::system, "lock " + path + ": " + what + ": " + std::strerror(err));
}

// FNV-1a: a file name for a path that is the same in every build (std::hash need not be).
std::string fnv1a_hex(std::string_view text) {
  std::uint64_t h = 14695981039346656037ULL;
  for (const char c : text) {
    h ^= static_cast<unsigned char>(c);
    h *= 1099511628211ULL;
  }
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

// The pid the holder wrote, 0 if none can be read. The holder writes it right after its flock,
// so a reader that comes in between sees an empty file (or the pid of a dead predecessor):
// it waits for a live pid a little.
pid_t read_holder(int fd) {
  pid_t pid = 0;
  for (int attempt = 0; attempt < 20; ++attempt) {
    char buf[32] = {};
    const ssize_t n = ::pread(fd, buf, sizeof buf - 1, 0);
    pid = 0;
    if (n > 0) std::from_chars(buf, buf + n, pid);
    if (pid > 0 && (::kill(pid, 0) == 0 || errno == EPERM)) return pid;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return pid;
}

}  // namespace

std::vector<LockTarget> lock_targets(std::span<const config::BusConfig> buses, const std::string& config_path) {
  std::vector<LockTarget> targets;
  bool any_sim = false;
  for (const auto& b : buses) {
    if (b.is_sim()) {
      any_sim = true;
      continue;
    }
    LockTarget t{b.interface, b.interface + ".lock"};  // interface names have no '/' (config)
    if (std::find(targets.begin(), targets.end(), t) == targets.end()) targets.push_back(std::move(t));
  }
  if (any_sim) {
    std::error_code ec;
    std::string path = config_path;
    if (!config_path.empty()) {
      const auto canonical = std::filesystem::weakly_canonical(config_path, ec);
      if (!ec) path = canonical.string();
    }
    // ':' cannot be in an interface name, so the two kinds of file never meet.
    targets.push_back({"sim (" + path + ")", "sim:" + fnv1a_hex(path) + ".lock"});
  }
  return targets;
}

InstanceLock::InstanceLock(const std::string& dir, std::span<const LockTarget> targets) : dir_(dir) {
  try {
    (void)make_runtime_directory(dir, kControlGroup);
  } catch (const std::system_error& e) {
    throw Error(ErrorKind::system, std::string("lock directory ") + e.what());
  }
  try {
    for (const auto& target : targets) take(target);
  } catch (...) {
    release();  // none or all: give back what was taken (no destructor for a throwing constructor)
    throw;
  }
}

void InstanceLock::take(const LockTarget& target) {
  const std::string path = dir_ + "/" + target.file;
  // A releasing holder removes its file: the lock taken must be on the file still at the path.
  for (int attempt = 0; attempt < 100; ++attempt) {
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC | O_NOFOLLOW, 0644);
    if (fd < 0) throw system_error(path, "open", errno);
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      if (err != EWOULDBLOCK) {
        ::close(fd);
        throw system_error(path, "flock", err);
      }
      const pid_t holder = read_holder(fd);
      ::close(fd);
      throw InstanceLockError(target.name + " is already driven by " +
                                  (holder > 0 ? "teleopd pid " + std::to_string(holder) : "another teleopd") +
                                  " (lock " + path + ")",
                              holder, path);
    }
    struct stat locked {}, now {};
    if (::fstat(fd, &locked) == 0 && ::stat(path.c_str(), &now) == 0 && locked.st_dev == now.st_dev &&
        locked.st_ino == now.st_ino) {
      const std::string content = std::to_string(::getpid()) + "\n" + target.name + "\n";
      if (::ftruncate(fd, 0) != 0 ||
          ::pwrite(fd, content.data(), content.size(), 0) != static_cast<ssize_t>(content.size())) {
        const int err = errno;
        ::close(fd);
        throw system_error(path, "write", err);
      }
      held_.push_back({fd, path});
      return;
    }
    ::close(fd);
  }
  throw system_error(path, "the file keeps being replaced", EAGAIN);
}

InstanceLock::InstanceLock(InstanceLock&& other) noexcept
    : dir_(std::move(other.dir_)), held_(std::move(other.held_)) {
  other.held_.clear();
}

InstanceLock::~InstanceLock() { release(); }

void InstanceLock::release() noexcept {
  for (auto& h : held_) {
    ::unlink(h.path.c_str());  // while still locked: a waiting opener sees the change and retries
    ::close(h.fd);
  }
  held_.clear();
}

std::vector<std::string> InstanceLock::files() const {
  std::vector<std::string> out;
  for (const auto& h : held_) out.push_back(h.path);
  return out;
}

std::string lock_directory() {
  const char* env = std::getenv(kLockDirEnv);
  return env != nullptr && *env != '\0' ? env : kDefaultLockDir;
}

InstanceLock lock_instance(std::span<const config::BusConfig> buses, const std::string& config_path) {
  const auto targets = lock_targets(buses, config_path);
  const std::string dir = lock_directory();
  try {
    return InstanceLock(dir, targets);
  } catch (const InstanceLockError&) {
    throw;
  } catch (const Error& e) {
    const bool sim_only = std::all_of(buses.begin(), buses.end(), [](const auto& b) { return b.is_sim(); });
    const char* xdg = std::getenv("XDG_RUNTIME_DIR");
    const bool may_fall_back = dir == kDefaultLockDir && sim_only && ::geteuid() != 0 && xdg != nullptr && *xdg != '\0';
    if (!may_fall_back) {
      throw Error(ErrorKind::system,
                  std::string(e.what()) + " (every teleopd on this machine takes its locks in " + dir +
                      ": run it as root or as the service, or set " + kLockDirEnv +
                      " to a directory they all use)");
    }
    const std::string fallback = std::string(xdg) + "/teleopd";
    log_notice("%s (sim buses only, not root): locks in %s instead", e.what(), fallback.c_str());
    return InstanceLock(fallback, targets);
  }
}

}  // namespace teleop::daemon
