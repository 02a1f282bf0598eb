// Nothing lost at scale: a 10 s lock-step run of 64 spheres over DDS records
// every sample of each per-step stream (64,000 each). Long (label `long`).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "tests/support/domain.h"
#include "tests/support/process.h"

namespace direx {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

TEST(Scale, SixtyFourSpheresLockStepRecordEverySample) {
  const std::string dir = ::testing::TempDir() + "scale_64";
  fs::remove_all(dir);
  fs::create_directories(dir);
  {
    std::ofstream spec(dir + "/spec.pbtxt");
    spec << "name: \"scale64\"\nduration_s: 10\n"
            "controller { form: MOTOR_SPACE drive_motors: true ownership_strength: 10 }\n";
    for (int i = 0; i < 64; ++i) spec << "robots { id: " << i << " }\n";
  }
  testing::Process direx(testing::binary("direx"),
                         {"run", dir + "/spec.pbtxt", "--runs-dir", dir, "--quiet", "--set",
                          "domain_id=" + std::to_string(testing::unique_domain_id())});
  const auto code = direx.wait_exit(900s);
  ASSERT_TRUE(code.has_value()) << direx.describe();
  ASSERT_EQ(*code, 0) << direx.describe();
  std::string out = direx.stdout_text();
  while (!out.empty() && out.back() == '\n') out.pop_back();
  const fs::path run = out.substr(out.find_last_of('\n') + 1);
  std::ifstream in(run / "summary.json");
  const auto summary = nlohmann::json::parse(in);
  for (const char* topic : {"sensors", "motors", "exploration", "controller_state"}) {
    EXPECT_EQ(summary["topics"][topic]["count"], 64000) << topic;
    EXPECT_EQ(summary["topics"][topic]["dropped"], 0) << topic;
    EXPECT_EQ(summary["topics"][topic]["sequence_gaps"], 0) << topic;
  }
}

}  // namespace
}  // namespace direx
