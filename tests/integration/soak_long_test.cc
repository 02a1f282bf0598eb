// Soak, short: tests/bench/soak.sh for 5 simulated minutes (16 spheres
// free-running at real time, direx-controller and the recorder over DDS):
// resident memory flat after 2 min, 0 drops, every step driven by a fresh
// command. The hour of docs/BENCHMARKS.md "Soak" is the same script with its
// defaults. Long (label `long`).
#include <gtest/gtest.h>

#include <filesystem>

#include "tests/support/domain.h"
#include "tests/support/process.h"

namespace direx {
namespace {

using namespace std::chrono_literals;

TEST(Soak, SixteenSpheresAtRealTimeFiveMinutes) {
  const std::string dir = ::testing::TempDir() + "soak_16";
  std::filesystem::remove_all(dir);
  const std::string bin = std::filesystem::path(testing::binary("direx")).parent_path().string();
  testing::Process soak(std::string(DIREX_SOURCE_DIR) + "/tests/bench/soak.sh",
                        {"-b", bin, "-d", "300", "-w", "120", "-s", "5", "-o", dir, "-D",
                         std::to_string(testing::unique_domain_id())});
  const auto code = soak.wait_exit(900s);
  ASSERT_TRUE(code.has_value()) << soak.describe();
  EXPECT_EQ(*code, 0) << soak.stdout_text() << soak.stderr_text();
  EXPECT_NE(soak.stdout_text().find("SOAK PASSED"), std::string::npos) << soak.stdout_text();
}

}  // namespace
}  // namespace direx
