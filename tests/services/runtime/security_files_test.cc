// The security configuration of a participant (services/runtime/security.h)
// without DDS: identities from service names, the spec's checks, and the
// file checks' messages. The plugins at work: tests/integration/security_test.cc.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <functional>
#include <map>
#include <stdexcept>

#include "services/runtime/security.h"
#include "services/runtime/spec.h"

namespace direx {
namespace {

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(SecurityFiles, IdentityFollowsTheServiceName) {
  EXPECT_EQ(security_identity_for_service("direx-sim"), "sim");
  EXPECT_EQ(security_identity_for_service("direx-controller"), "controller");
  EXPECT_EQ(security_identity_for_service("direx-monitor record"), "monitor");
  EXPECT_EQ(security_identity_for_service("direx-monitor topic echo"), "monitor");
  EXPECT_EQ(security_identity_for_service("direx-monitor bridge"), "bridge");
  EXPECT_EQ(security_identity_for_service("direx-monitor replay"), "replay");
  EXPECT_EQ(security_identity_for_service("direx-launcher"), "launcher");
  EXPECT_EQ(security_identity_for_service("direx-demo-ping"), "demo");
  EXPECT_EQ(security_identity_for_service("direx-node"), "");
  EXPECT_EQ(security_identity_for_service("sim"), "");
}

TEST(SecurityFiles, OnlyDriversPublishMotorsAndOnlyTheSimTheWorld) {
  for (const SecurityIdentity& id : security_identities()) {
    if (id.partitions == std::vector<std::string>{"replay*"}) continue;  // below
    EXPECT_TRUE(id.partitions.empty()) << id.name;
    auto publishes = [&](const std::string& topic) {
      return std::find(id.publishes.begin(), id.publishes.end(), topic) != id.publishes.end();
    };
    const bool driver = id.name == "controller" || id.name == "player" || id.name == "rl";
    EXPECT_EQ(publishes("motors"), driver) << id.name;
    for (const char* world : {"sensors", "poses", "episodes"}) {
      EXPECT_EQ(publishes(world), id.name == "sim") << id.name << " " << world;
    }
  }
  const SecurityIdentity* monitor = find_security_identity("monitor");
  ASSERT_NE(monitor, nullptr);
  EXPECT_EQ(monitor->publishes, (std::vector<std::string>{"health", "schema"}));
  // The bridge sends the page's controls, and no data stream.
  const SecurityIdentity* bridge = find_security_identity("bridge");
  ASSERT_NE(bridge, nullptr);
  EXPECT_EQ(bridge->publishes,
            (std::vector<std::string>{"sim_control", "options", "parameters", "health", "schema"}));
}

// The replay identity republishes every recorded topic, motors too, but only in
// partitions named replay*: never into a live run.
TEST(SecurityFiles, ReplayPublishesEverythingOnlyInReplayPartitions) {
  const SecurityIdentity* replay = find_security_identity("replay");
  ASSERT_NE(replay, nullptr);
  EXPECT_EQ(replay->publishes, (std::vector<std::string>{"*"}));
  EXPECT_EQ(replay->partitions, (std::vector<std::string>{"replay*"}));
  SecurityConfig config;
  config.set_enabled(true);
  config.set_dir("/nowhere");
  config.set_identity("replay");
  EXPECT_EQ(ErrorOf([&] { check_security_partition(config, "replay"); }), "");
  EXPECT_EQ(ErrorOf([&] { check_security_partition(config, "replay-run7"); }), "");
  const std::string live = ErrorOf([&] { check_security_partition(config, "run7"); });
  EXPECT_NE(live.find("publishes only in partitions replay*, not in 'run7'"), std::string::npos)
      << live;
  EXPECT_NE(ErrorOf([&] { check_security_partition(config, ""); }), "");
  // Other identities publish in any partition; without security nothing is checked.
  config.set_identity("sim");
  EXPECT_EQ(ErrorOf([&] { check_security_partition(config, "run7"); }), "");
  config.set_identity("replay");
  config.set_enabled(false);
  EXPECT_EQ(ErrorOf([&] { check_security_partition(config, "run7"); }), "");
}

TEST(SecurityFiles, ResolvedSecurityNeedsADirAndAnIdentity) {
  SecurityConfig off;
  EXPECT_EQ(resolved_security(off, "direx-node").identity(), "");
  SecurityConfig on;
  on.set_enabled(true);
  EXPECT_NE(ErrorOf([&] { resolved_security(on, "direx-sim"); }).find("security.dir"),
            std::string::npos);
  on.set_dir("/nowhere");
  EXPECT_EQ(resolved_security(on, "direx-sim").identity(), "sim");
  EXPECT_NE(
      ErrorOf([&] { resolved_security(on, "direx-node"); }).find("no identity for 'direx-node'"),
      std::string::npos);
  on.set_identity("player");
  EXPECT_EQ(resolved_security(on, "direx-sim").identity(), "player");
}

TEST(SecurityFiles, MissingFilesAreNamed) {
  const std::string dir = ::testing::TempDir() + "direx-no-security-files";
  std::filesystem::remove_all(dir);
  const std::string error = ErrorOf([&] { check_security_files(security_files(dir, "sim")); });
  EXPECT_NE(error.find(dir + "/ca.pem: no CA certificate"), std::string::npos) << error;
  EXPECT_NE(error.find("direx security init"), std::string::npos) << error;
}

TEST(SecurityFiles, TheSpecRangeChecksTheIdentity) {
  const std::string error = ErrorOf([] {
    load_spec("", {"security.enabled=true", "security.identity=root"});
  });
  EXPECT_NE(error.find("security.identity"), std::string::npos) << error;
  EXPECT_NE(error.find("controller"), std::string::npos) << error;
  const ExperimentSpec spec = load_spec("", {"security.enabled=true", "security.dir=/x"});
  EXPECT_TRUE(spec.security().enabled());
}

TEST(SecurityFiles, PropertiesTurnOnTheThreePlugins) {
  const auto properties = security_properties(security_files("/s", "monitor"));
  std::map<std::string, std::string> p(properties.begin(), properties.end());
  EXPECT_EQ(p["dds.sec.auth.plugin"], "builtin.PKI-DH");
  EXPECT_EQ(p["dds.sec.access.plugin"], "builtin.Access-Permissions");
  EXPECT_EQ(p["dds.sec.crypto.plugin"], "builtin.AES-GCM-GMAC");
  EXPECT_EQ(p["dds.sec.access.builtin.Access-Permissions.permissions"],
            "file:///s/monitor/permissions.p7s");
  EXPECT_EQ(p["dds.sec.auth.builtin.PKI-DH.identity_certificate"], "file:///s/monitor/cert.pem");
}

}  // namespace
}  // namespace direx
