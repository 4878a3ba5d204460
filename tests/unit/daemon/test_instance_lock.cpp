// The instance lock: one teleopd per set of buses (instance_lock.hpp).
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "teleop/daemon/instance_lock.hpp"

namespace teleop::daemon {
namespace {

namespace fs = std::filesystem;

config::BusConfig bus(const std::string& name, const std::string& interface) {
  config::BusConfig b;
  b.name = name;
  b.interface = interface;
  return b;
}

std::string read_file(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class InstanceLockTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fs::temp_directory_path() / ("teleop-lock-" + std::to_string(::getpid()));
    fs::remove_all(dir);
    locks = (dir / "run" / "teleopd").string();  // missing: the lock creates it
  }
  void TearDown() override { fs::remove_all(dir); }

  // A child process that takes the locks, reports through a pipe, and waits to be killed.
  pid_t hold_in_child(const std::vector<LockTarget>& targets) {
    int p[2];
    EXPECT_EQ(::pipe(p), 0);
    const pid_t child = ::fork();
    if (child == 0) {
      ::close(p[0]);
      try {
        InstanceLock held(locks, targets);
        (void)::write(p[1], "1", 1);
        for (;;) ::pause();
      } catch (...) {
        (void)::write(p[1], "0", 1);
      }
      ::_exit(1);
    }
    ::close(p[1]);
    char c = 0;
    EXPECT_EQ(::read(p[0], &c, 1), 1);
    ::close(p[0]);
    EXPECT_EQ(c, '1') << "the child could not take the lock";
    return child;
  }

  static void kill_child(pid_t child) {
    ::kill(child, SIGKILL);
    int status = 0;
    ::waitpid(child, &status, 0);
  }

  fs::path dir;
  std::string locks;
};

TEST(InstanceLockTargets, OnePerInterfaceAndOneForTheSimBusesOfAConfigFile) {
  const std::vector<config::BusConfig> can = {bus("left", "vcan0"), bus("right", "can1")};
  const auto targets = lock_targets(can, "/etc/teleopd/teleopd.yaml");
  ASSERT_EQ(targets.size(), 2u);
  EXPECT_EQ(targets[0], (LockTarget{"vcan0", "vcan0.lock"}));
  EXPECT_EQ(targets[1], (LockTarget{"can1", "can1.lock"}));

  // Two sim buses are one lock, named by the config's canonical path: two spellings of one file
  // meet, two files do not.
  const fs::path tmp = fs::temp_directory_path();
  const std::vector<config::BusConfig> sim = {bus("sim0", "sim"), bus("sim1", "sim")};
  const auto a = lock_targets(sim, (tmp / "x" / ".." / "a.yaml").string());
  const auto a2 = lock_targets(sim, (fs::canonical(tmp) / "a.yaml").string());
  const auto b = lock_targets(sim, (tmp / "b.yaml").string());
  ASSERT_EQ(a.size(), 1u);
  EXPECT_EQ(a, a2);
  EXPECT_NE(a[0].file, b[0].file);
  EXPECT_EQ(a[0].name, "sim (" + (fs::canonical(tmp) / "a.yaml").string() + ")");
  EXPECT_EQ(a[0].file.rfind("sim:", 0), 0u) << a[0].file;  // never an interface's name ("sim:" is not one)
}

TEST_F(InstanceLockTest, ASecondHolderIsRefusedWithThePidAndTheFile) {
  const std::vector<LockTarget> targets = {{"vcan0", "vcan0.lock"}};
  const pid_t child = hold_in_child(targets);
  const std::string file = locks + "/vcan0.lock";
  EXPECT_EQ(read_file(file), std::to_string(child) + "\nvcan0\n");
  try {
    InstanceLock second(locks, targets);
    ADD_FAILURE() << "a second instance took the lock";
  } catch (const InstanceLockError& e) {
    EXPECT_EQ(std::string(e.what()),
              "vcan0 is already driven by teleopd pid " + std::to_string(child) + " (lock " + file + ")");
    EXPECT_EQ(e.holder(), child);
    EXPECT_EQ(e.file(), file);
    EXPECT_EQ(e.kind(), ErrorKind::system);
  }
  kill_child(child);
}

TEST_F(InstanceLockTest, AStaleLockOfAKilledHolderDoesNotBlock) {
  const std::vector<LockTarget> targets = {{"vcan0", "vcan0.lock"}};
  const pid_t child = hold_in_child(targets);
  kill_child(child);  // SIGKILL: no clean-up, the file and its pid stay
  const std::string file = locks + "/vcan0.lock";
  ASSERT_TRUE(fs::exists(file));
  EXPECT_EQ(read_file(file), std::to_string(child) + "\nvcan0\n");
  InstanceLock next(locks, targets);
  EXPECT_EQ(read_file(file), std::to_string(::getpid()) + "\nvcan0\n");  // the new holder's pid
}

TEST_F(InstanceLockTest, AllOrNone) {
  const pid_t child = hold_in_child({{"vcan1", "vcan1.lock"}});
  const std::vector<LockTarget> both = {{"vcan0", "vcan0.lock"}, {"vcan1", "vcan1.lock"}};
  EXPECT_THROW(InstanceLock(locks, both), InstanceLockError);
  // vcan0 was taken on the way and given back: another instance on vcan0 alone is not refused.
  EXPECT_NO_THROW(InstanceLock(locks, std::vector<LockTarget>{{"vcan0", "vcan0.lock"}}));
  kill_child(child);
  InstanceLock all(locks, both);
  EXPECT_EQ(all.files(), (std::vector<std::string>{locks + "/vcan0.lock", locks + "/vcan1.lock"}));
}

TEST_F(InstanceLockTest, ReleasedOnDestructionAndTheFileRemoved) {
  const std::vector<LockTarget> targets = {{"vcan0", "vcan0.lock"}};
  {
    InstanceLock first(locks, targets);
    EXPECT_THROW(InstanceLock(locks, targets), InstanceLockError);  // another open file: refused too
  }
  EXPECT_FALSE(fs::exists(locks + "/vcan0.lock"));
  InstanceLock again(locks, targets);
  InstanceLock moved(std::move(again));  // the lock goes with the object
  EXPECT_THROW(InstanceLock(locks, targets), InstanceLockError);
}

TEST_F(InstanceLockTest, ADirectoryThatCannotBeUsedIsAClearError) {
  fs::create_directories(dir);
  { std::ofstream(dir / "file") << "not a directory"; }
  try {
    InstanceLock lock((dir / "file").string(), std::vector<LockTarget>{{"vcan0", "vcan0.lock"}});
    ADD_FAILURE() << "locked inside a regular file";
  } catch (const InstanceLockError&) {
    ADD_FAILURE() << "not a holder";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find((dir / "file").string()), std::string::npos) << e.what();
  }
}

TEST_F(InstanceLockTest, TheDirectoryComesFromTheEnvironment) {
  ::setenv(kLockDirEnv, locks.c_str(), 1);
  EXPECT_EQ(lock_directory(), locks);
  const std::vector<config::BusConfig> buses = {bus("b", "vcan7")};
  {
    InstanceLock lock = lock_instance(buses, "");
    EXPECT_EQ(lock.directory(), locks);
    EXPECT_TRUE(fs::exists(locks + "/vcan7.lock"));
  }
  ::unsetenv(kLockDirEnv);
  EXPECT_EQ(lock_directory(), kDefaultLockDir);
}

}  // namespace
}  // namespace teleop::daemon
