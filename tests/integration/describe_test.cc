// Every direx binary in the build tree answers --describe with its topic
// table as JSON, without starting anything.
#include <dirent.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <nlohmann/json.hpp>

#include "tests/support/process.h"

namespace direx {
namespace {

using namespace std::chrono_literals;

std::vector<std::string> direx_binaries() {
  std::vector<std::string> names;
  const std::string dir = direx::testing::binary("");
  if (DIR* d = opendir(dir.c_str())) {
    while (const dirent* entry = readdir(d)) {
      const std::string name = entry->d_name;
      if (name.rfind("direx-", 0) == 0) names.push_back(name);
    }
    closedir(d);
  }
  std::sort(names.begin(), names.end());
  return names;
}

TEST(Describe, EveryBinaryPrintsItsTopicsAsJson) {
  const auto names = direx_binaries();
  ASSERT_GE(names.size(), 2u) << "no direx binaries in " << direx::testing::binary("");
  for (const auto& name : names) {
    SCOPED_TRACE(name);
    direx::testing::Process p(direx::testing::binary(name), {"--describe"});
    const auto code = p.wait_exit(20s);
    ASSERT_TRUE(code.has_value()) << p.describe();
    EXPECT_EQ(*code, 0) << p.describe();
    nlohmann::json j;
    ASSERT_NO_THROW(j = nlohmann::json::parse(p.stdout_text())) << p.describe();
    EXPECT_EQ(j["service"], name);
    ASSERT_TRUE(j["topics"].is_array());
    for (const auto& t : j["topics"]) {
      EXPECT_TRUE(t.contains("topic") && t.contains("type") && t.contains("qos")) << t.dump();
    }
  }
}

}  // namespace
}  // namespace direx
