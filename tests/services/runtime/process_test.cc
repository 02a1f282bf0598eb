// direx::Process reports the exit code and the CPU time of its child.
#include "services/runtime/process.h"

#include <gtest/gtest.h>

#include <chrono>
#include <csignal>

namespace direx {
namespace {

TEST(Process, ReportsTheChildsCpuTimeAfterItExits) {
  const auto start = std::chrono::steady_clock::now();
  // A busy shell loop: a few hundred ms of CPU in the child, none in us.
  Process busy("/bin/sh", {"-c", "i=0; while [ $i -lt 300000 ]; do i=$((i+1)); done"});
  ASSERT_EQ(busy.wait_exit(std::chrono::seconds(60)), 0);
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const auto cpu = busy.cpu_seconds();
  ASSERT_TRUE(cpu.has_value());
  EXPECT_GT(*cpu, 0.05);
  EXPECT_LE(*cpu, wall + 0.05);  // one single-threaded child cannot use more than the wall time

  Process idle("/bin/true", {});
  ASSERT_EQ(idle.wait_exit(std::chrono::seconds(10)), 0);
  ASSERT_TRUE(idle.cpu_seconds().has_value());
  EXPECT_LT(*idle.cpu_seconds(), *cpu);
}

TEST(Process, HasNoCpuTimeWhileRunning) {
  Process sleeper("/bin/sleep", {"30"});
  EXPECT_FALSE(sleeper.cpu_seconds().has_value());
  sleeper.signal(SIGKILL);
  EXPECT_EQ(sleeper.wait_exit(std::chrono::seconds(10)), 128 + SIGKILL);
  EXPECT_TRUE(sleeper.cpu_seconds().has_value());
}

}  // namespace
}  // namespace direx
