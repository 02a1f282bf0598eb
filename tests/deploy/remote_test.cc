// deploy/launcher/remote.h: the ssh command line, the remote service's
// watchdog script (run here with /bin/sh, no ssh: closing its stdin stops the
// service and its exit status comes back), and the spec a host reads.
#include "deploy/launcher/remote.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>

#include "services/runtime/process.h"
#include "services/runtime/spec.h"

namespace direx::launch {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;
namespace fs = std::filesystem;

ExperimentSpec ThreeHosts() {
  ExperimentSpec spec = default_spec();
  spec.mutable_network()->add_interfaces("10.77.0.1");
  for (const auto& [name, address] : {std::pair<const char*, const char*>{"a", "10.77.0.2"},
                                      {"b", "10.77.0.3"},
                                      {"c", "10.77.0.4"}}) {
    HostSpec* h = spec.add_hosts();
    h->set_name(name);
    h->set_address(address);
  }
  spec.mutable_hosts(1)->set_user("lab");
  spec.mutable_hosts(1)->set_ssh_port(2222);
  spec.mutable_hosts(1)->set_identity_file("/keys/b");
  spec.mutable_ssh()->set_identity_file("/keys/all");
  spec.mutable_ssh()->set_known_hosts("/keys/known_hosts");
  ServiceLaunch* s = spec.add_services();
  s->set_name("controller");
  s->set_binary("direx-controller");
  s->set_host("b");
  return spec;
}

bool Has(const std::vector<std::string>& args, const std::string& a, const std::string& b) {
  for (size_t i = 0; i + 1 < args.size(); ++i)
    if (args[i] == a && args[i + 1] == b) return true;
  return false;
}

TEST(Remote, ShellQuoteSurvivesQuotes) {
  EXPECT_EQ(shell_quote("plain"), "'plain'");
  EXPECT_EQ(shell_quote("it's"), "'it'\\''s'");
  Process echo("/bin/sh", {"-c", "printf %s " + shell_quote("a 'b' $c \"d\"")});
  ASSERT_EQ(echo.wait_exit(10s).value_or(-1), 0);
  EXPECT_EQ(echo.stdout_text(), "a 'b' $c \"d\"");
}

TEST(Remote, SshRunsInBatchModeWithTheHostsKeys) {
  const ExperimentSpec spec = ThreeHosts();
  const RemoteHost a = remote_host(spec, "a", "/opt/direx/bin", "run-1");
  EXPECT_EQ(a.destination, "10.77.0.2");
  EXPECT_EQ(a.bin_dir, "/opt/direx/bin");
  EXPECT_EQ(a.work_dir, "/tmp/direx-remote/run-1/a");
  EXPECT_TRUE(Has(a.ssh_options, "-o", "BatchMode=yes"));
  EXPECT_TRUE(Has(a.ssh_options, "-o", "StrictHostKeyChecking=yes"));
  EXPECT_TRUE(Has(a.ssh_options, "-i", "/keys/all"));
  EXPECT_TRUE(Has(a.ssh_options, "-o", "UserKnownHostsFile=/keys/known_hosts"));
  const RemoteHost b = remote_host(spec, "b", "/opt/direx/bin", "run-1");
  EXPECT_EQ(b.destination, "lab@10.77.0.3");
  EXPECT_TRUE(Has(b.ssh_options, "-i", "/keys/b"));  // the host's own key wins
  EXPECT_TRUE(Has(b.ssh_options, "-p", "2222"));
  const auto args = ssh_args(b, "true");
  ASSERT_GE(args.size(), 2u);
  EXPECT_EQ(args[args.size() - 2], "lab@10.77.0.3");
  EXPECT_EQ(args.back(), "true");
}

TEST(Remote, UsedHostsAreThoseWithServices) {
  ExperimentSpec spec = ThreeHosts();
  EXPECT_EQ(used_hosts(spec), std::vector<std::string>{"b"});
  spec.mutable_discovery()->set_start(true);
  spec.mutable_discovery()->set_host("a");
  EXPECT_EQ(used_hosts(spec), (std::vector<std::string>{"a", "b"}));
}

TEST(Remote, AHostsSpecUsesItsAddressAndWorkFolder) {
  ExperimentSpec spec = ThreeHosts();
  const RemoteHost b = remote_host(spec, "b", "/bin", "run-1");
  // Without a discovery server: every address of the run is an initial peer.
  ExperimentSpec for_b = spec_for_host(spec, b);
  ASSERT_EQ(for_b.network().interfaces_size(), 1);
  EXPECT_EQ(for_b.network().interfaces(0), "10.77.0.3");
  EXPECT_EQ(for_b.run_dir(), "/tmp/direx-remote/run-1/b");
  EXPECT_THAT(std::vector<std::string>(for_b.network().initial_peers().begin(),
                                       for_b.network().initial_peers().end()),
              ::testing::ElementsAre("10.77.0.1", "10.77.0.2", "10.77.0.3", "10.77.0.4"));
  EXPECT_EQ(local_network(spec).initial_peers_size(), 4);
  // With a discovery server, no peers are added.
  spec.mutable_network()->set_discovery_server("10.77.0.2:11811");
  EXPECT_EQ(spec_for_host(spec, b).network().initial_peers_size(), 0);
  EXPECT_EQ(local_network(spec).initial_peers_size(), 0);
  // The host's spec passes the spec check as it is.
  EXPECT_NO_THROW(validate_spec(spec_for_host(spec, b)));
}

TEST(Remote, ParsesTheRemoteLine) {
  std::string host;
  int pid = 0;
  EXPECT_FALSE(parse_remote_line("", &host, &pid));
  EXPECT_FALSE(parse_remote_line("direx-remote: half", &host, &pid));
  EXPECT_TRUE(parse_remote_line("x\ndirex-remote: lab-3 4242\n[..] started\n", &host, &pid));
  EXPECT_EQ(host, "lab-3");
  EXPECT_EQ(pid, 4242);
}

// The script a host runs, without ssh: stdin closes, the service stops.
TEST(Remote, ClosingStdinStopsTheService) {
  const fs::path dir = fs::path(::testing::TempDir()) / "remote_watchdog";
  fs::create_directories(dir);
  RemoteHost host;
  host.work_dir = dir.string();
  // A service that exits 7 on SIGTERM and leaves a file where it ran.
  const std::string service =
      "trap 'echo stopped > stopped.txt; exit 7' TERM; echo up; while :; do sleep 0.05; done";
  Process p("/bin/sh", {"-c", remote_service_command(host, "sh", {"-c", service})}, "", true);
  ASSERT_TRUE(p.wait_for_stdout("up", 10s)) << p.describe();
  std::string name;
  int pid = 0;
  ASSERT_TRUE(p.wait_for_stderr("\n", 10s)) << p.describe();
  ASSERT_TRUE(parse_remote_line(p.stderr_text(), &name, &pid)) << p.stderr_text();
  EXPECT_EQ(kill(pid, 0), 0);
  EXPECT_FALSE(p.wait_exit(300ms).has_value());  // runs while stdin is open
  p.close_stdin();
  EXPECT_EQ(p.wait_exit(10s).value_or(-1), 7) << p.describe();
  std::ifstream stopped(dir / "stopped.txt");
  std::string line;
  EXPECT_TRUE(std::getline(stopped, line));
  EXPECT_EQ(line, "stopped");
}

// SIGTERM to the script (sshd's hang-up on a closed session) stops it too.
TEST(Remote, TermToTheScriptStopsTheService) {
  RemoteHost host;
  host.work_dir = ::testing::TempDir();
  Process p("/bin/sh",
            {"-c", remote_service_command(host, "sh",
                                          {"-c",
                                           "trap 'exit 0' TERM; echo up; "
                                           "while :; do sleep 0.05; done"})},
            "", true);
  ASSERT_TRUE(p.wait_for_stdout("up", 10s)) << p.describe();
  ASSERT_TRUE(p.wait_for_stderr("direx-remote: ", 10s)) << p.describe();
  p.signal(SIGTERM);
  EXPECT_EQ(p.wait_exit(10s).value_or(-1), 0) << p.describe();
}

}  // namespace
}  // namespace direx::launch
