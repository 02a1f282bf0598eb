// A run across hosts (deploy/launcher/remote.h), on hosts the test makes:
// network namespaces a, b, c (and d for the discovery server; a client on
// the server's own address without shared memory never matched it here)
// joined by veth pairs on a private bridge
// (10.213.<domain>.0/24; the bridge, in this machine's own namespace, is .1),
// each running its own sshd with a host key and a client key made for the test
// in a temporary folder. No namespace has a route beyond the bridge's subnet,
// so nothing leaves for any other address. Everything made here (namespaces,
// bridge, the processes in the namespaces, sshd, shared-memory leftovers) is
// removed at the end, also when the test fails.
//
//  * MultiHostEqualsSingleHost: sim on a, controller on b, recorder on c,
//    lock-step, seed 1, with a Fast DDS discovery server the launcher starts
//    on d: the same timeline_0.csv, byte for byte, as the run on this machine;
//    `direx-monitor topic echo` on this machine sees sensors through the
//    server; a capture on the machine's real interfaces counts 0 RTPS packets
//    (and one on the bridge, the positive control, counts some).
//  * LinkFailure: the link to b goes down mid-run: the launcher names host b
//    and the controller within the participant lease, exits non-zero, and the
//    recording (from c) reads back.
//
// Needs root, ip, sshd, ssh, fast-discovery-server and tcpdump
// (deploy/install.sh --with-test-tools); skipped otherwise. Its domain (and
// so its subnet) comes from tests/support/domain.h.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <memory>
#include <set>
#include <sstream>

#include "monitor/mcap_reader.h"
#include "tests/support/domain.h"
#include "tests/support/process.h"
#include "tests/support/wait.h"

namespace direx {
namespace {

using namespace std::chrono_literals;
using direx::testing::binary;
using direx::testing::Process;
using ::testing::HasSubstr;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

const char* const kTools[] = {"/usr/sbin/ip",
                              "/usr/sbin/sshd",
                              "/usr/bin/ssh",
                              "/usr/bin/ssh-keygen",
                              "/usr/bin/fast-discovery-server",
                              "/usr/bin/tcpdump"};

std::string Read(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string LastLine(const std::string& text) {
  std::string t = text;
  while (!t.empty() && t.back() == '\n') t.pop_back();
  return t.substr(t.find_last_of('\n') + 1);
}

// Runs a command to its end; its exit code (-1 at the timeout) and output.
int Sh(const std::string& program, const std::vector<std::string>& args, std::string* out = nullptr,
       std::chrono::milliseconds timeout = 30s) {
  Process p(program, args);
  const int code = p.wait_exit(timeout).value_or(-1);
  if (out != nullptr) *out = p.stdout_text() + p.stderr_text();
  return code;
}

std::set<std::string> InterfacesUp() {
  std::set<std::string> names;
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return names;
  for (ifaddrs* i = list; i != nullptr; i = i->ifa_next) {
    if ((i->ifa_flags & IFF_UP) != 0) names.insert(i->ifa_name);
  }
  freeifaddrs(list);
  return names;
}

// Namespaces a, b, c (the services) and d (the discovery server) on a
// bridge, each with an sshd.
constexpr int kHosts = 4;
class TestHosts {
 public:
  explicit TestHosts(int domain)
      : domain_(domain),
        prefix_("dx" + std::to_string(domain)),
        subnet_("10.213." + std::to_string(domain) + "."),
        dir_(fs::path(::testing::TempDir()) / ("hosts_" + std::to_string(domain))) {}

  ~TestHosts() { Remove(); }

  // Empty on success, else what failed.
  std::string Make() {
    Remove();  // what a killed earlier run left
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::string out;
    auto ip = [&](std::vector<std::string> args) {
      if (Sh("/usr/sbin/ip", args, &out) != 0) {
        std::string line = "ip";
        for (const auto& a : args) line += " " + a;
        throw std::runtime_error(line + ": " + out);
      }
    };
    auto keygen = [&](const fs::path& key) {
      if (Sh("/usr/bin/ssh-keygen", {"-q", "-t", "ed25519", "-N", "", "-f", key.string()}, &out) !=
          0)
        throw std::runtime_error("ssh-keygen: " + out);
    };
    try {
      keygen(dir_ / "client_key");
      fs::copy_file(dir_ / "client_key.pub", dir_ / "authorized_keys");
      fs::permissions(dir_ / "authorized_keys", fs::perms::owner_read | fs::perms::owner_write);
      ip({"link", "add", Bridge(), "type", "bridge"});
      ip({"addr", "add", BridgeAddress() + "/24", "dev", Bridge()});
      ip({"link", "set", Bridge(), "up"});
      fs::create_directories("/run/sshd");  // sshd's privilege separation folder
      std::ofstream known(dir_ / "known_hosts");
      for (int i = 0; i < kHosts; ++i) {
        const std::string ns = Namespace(i), outer = Veth(i, 0), inner = Veth(i, 1);
        ip({"netns", "add", ns});
        ip({"link", "add", outer, "type", "veth", "peer", "name", inner});
        ip({"link", "set", inner, "netns", ns});
        ip({"link", "set", outer, "master", Bridge()});
        ip({"link", "set", outer, "up"});
        ip({"-n", ns, "addr", "add", Address(i) + "/24", "dev", inner});
        ip({"-n", ns, "link", "set", inner, "up"});
        ip({"-n", ns, "link", "set", "lo", "up"});
        const fs::path host_key = dir_ / ("host_key_" + Name(i));
        keygen(host_key);
        std::istringstream pub(Read(host_key.string() + ".pub"));
        std::string type, key;
        pub >> type >> key;
        known << Address(i) << " " << type << " " << key << "\n";
        const fs::path config = dir_ / ("sshd_config_" + Name(i));
        std::ofstream(config) << "ListenAddress " << Address(i) << "\nPort 22\nHostKey "
                              << host_key.string() << "\nPidFile "
                              << (dir_ / ("sshd_" + Name(i) + ".pid")).string()
                              << "\nAuthorizedKeysFile " << (dir_ / "authorized_keys").string()
                              << "\nPermitRootLogin prohibit-password\nPasswordAuthentication no\n"
                                 "KbdInteractiveAuthentication no\nUsePAM no\nStrictModes no\n"
                                 "ClientAliveInterval 1\nClientAliveCountMax 3\nLogLevel ERROR\n";
        sshd_.push_back(std::make_unique<Process>(
            "/usr/sbin/ip", std::vector<std::string>{"netns", "exec", ns, "/usr/sbin/sshd", "-D",
                                                     "-e", "-f", config.string()}));
      }
      known.close();
      for (int i = 0; i < kHosts; ++i) {
        // sshd is up when a command runs over it.
        const bool up = direx::testing::wait_until(
            [&] {
              return Sh("/usr/bin/ssh", SshArgs(i, "true"), &out, 10s) == 0 ||
                     !sshd_[static_cast<size_t>(i)]->running();
            },
            20s);
        if (!up || !sshd_[static_cast<size_t>(i)]->running())
          throw std::runtime_error("sshd on " + Name(i) + ": " + out + "\n" +
                                   sshd_[static_cast<size_t>(i)]->describe());
      }
    } catch (const std::exception& e) {
      return e.what();
    }
    return {};
  }

  // Every process in the namespaces (sshd and what it started), then the
  // namespaces (their veth ends go with them), the bridge, /dev/shm leftovers.
  void Remove() {
    for (int i = 0; i < kHosts; ++i) {
      std::string pids;
      if (Sh("/usr/sbin/ip", {"netns", "pids", Namespace(i)}, &pids) == 0) {
        // SIGTERM first: a login shell's rc files (pyenv rehash in root's
        // .bashrc) keep a lock that only a clean exit removes.
        std::istringstream list(pids);
        std::vector<int> all;
        for (int pid = 0; list >> pid;) all.push_back(pid);
        for (int pid : all) kill(pid, SIGTERM);
        direx::testing::wait_until(
            [&] {
              for (int pid : all)
                if (kill(pid, 0) == 0) return false;
              return true;
            },
            3s);
        for (int pid : all) kill(pid, SIGKILL);
      }
    }
    sshd_.clear();
    for (int i = 0; i < kHosts; ++i) {
      Sh("/usr/sbin/ip", {"netns", "del", Namespace(i)});
      Sh("/usr/sbin/ip", {"link", "del", Veth(i, 0)});
    }
    Sh("/usr/sbin/ip", {"link", "del", Bridge()});
    direx::testing::clean_shared_memory();
  }

  std::vector<std::string> SshArgs(int i, const std::string& command) const {
    return {"-i",
            (dir_ / "client_key").string(),
            "-o",
            "IdentitiesOnly=yes",
            "-o",
            "UserKnownHostsFile=" + (dir_ / "known_hosts").string(),
            "-o",
            "StrictHostKeyChecking=yes",
            "-o",
            "BatchMode=yes",
            "-o",
            "ConnectTimeout=5",
            "root@" + Address(i),
            command};
  }

  std::string Name(int i) const { return std::string(1, static_cast<char>('a' + i)); }
  std::string Namespace(int i) const { return "direx-" + prefix_ + Name(i); }
  std::string Veth(int i, int side) const { return prefix_ + Name(i) + std::to_string(side); }
  std::string Bridge() const { return prefix_ + "br"; }
  std::string Address(int i) const { return subnet_ + std::to_string(2 + i); }
  std::string BridgeAddress() const { return subnet_ + "1"; }
  const fs::path& dir() const { return dir_; }
  const std::string& prefix() const { return prefix_; }

  // The spec overrides that place the default experiment's services on the
  // hosts: recorder on c, controller on b, sim on a, the discovery server on d.
  std::vector<std::string> Overrides(double lease_s) const {
    std::vector<std::string> sets;
    for (int i = 0; i < kHosts; ++i) {
      sets.insert(sets.end(), {"--set", "hosts[" + std::to_string(i) + "]={name: \"" + Name(i) +
                                            "\" address: \"" + Address(i) + "\" work_dir: \"" +
                                            (dir_ / ("work_" + Name(i))).string() + "\"}"});
    }
    sets.insert(
        sets.end(),
        {"--set",
         "services[0]={name: \"monitor\" binary: \"direx-monitor\" args: \"record\" host: \"c\"}",
         "--set", "services[1]={name: \"controller\" binary: \"direx-controller\" host: \"b\"}",
         "--set", "services[2]={name: \"sim\" binary: \"direx-sim\" host: \"a\"}", "--set",
         "discovery={start: true host: \"d\"}", "--ssh-identity", (dir_ / "client_key").string(),
         "--ssh-known-hosts", (dir_ / "known_hosts").string()});
    for (const std::string& s : Network(lease_s)) sets.insert(sets.end(), {"--set", s});
    return sets;
  }

  // This machine's side of the run (the launcher, topic echo).
  std::vector<std::string> Network(double lease_s) const {
    std::ostringstream lease;
    lease << lease_s;
    return {"network={interfaces: \"" + BridgeAddress() + "\" discovery_server: \"" + Address(3) +
            ":11811\" disable_shm: true participant_lease_s: " + lease.str() + "}"};
  }

 private:
  int domain_;
  std::string prefix_, subnet_;
  fs::path dir_;
  std::vector<std::unique_ptr<Process>> sshd_;
};

std::string Skip() {
  if (geteuid() != 0) return "needs root (network namespaces, sshd)";
  for (const char* tool : kTools)
    if (access(tool, X_OK) != 0)
      return std::string("needs ") + tool + " (deploy/install.sh --with-test-tools)";
  return {};
}

// tcpdump of RTPS packets on one interface, and its count when stopped.
const std::string kRtps = "udp[8:4] = 0x52545053";

long Captured(Process& capture) {
  capture.signal(SIGINT);
  capture.wait_exit(10s);
  const std::string err = capture.stderr_text();
  const auto at = err.find(" packets captured");
  if (at == std::string::npos) return -1;
  const auto start = err.rfind('\n', at);
  return std::stol(err.substr(start == std::string::npos ? 0 : start + 1, at));
}

std::string Spec() {
  return std::string(DIREX_SOURCE_DIR) + "/deploy/experiments/sphere_homeokinesis.pbtxt";
}

std::vector<std::string> Common(int domain, const std::string& runs, const std::string& duration) {
  return {"--runs-dir", runs, "--duration", duration, "--set",
          "domain_id=" + std::to_string(domain), "--set",
          "partition=hosts-" + std::to_string(domain),
          // A lock-step miss would change the run: on a loaded machine give it room.
          "--set", "sim.lockstep_timeout_s=60", "--quiet"};
}

// A bad host spec exits 2 naming file:line before any process or folder exists.
TEST(Hosts, BadHostSpecExitsTwoNamingTheLine) {
  const fs::path dir = fs::path(::testing::TempDir()) / "hosts_bad";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string runs = (dir / "runs").string();
  struct Case {
    std::string text, where, what;
  };
  const std::vector<Case> cases = {
      {"hosts { name: \"a\" address: \"10.0.0.300\" }\n", ":1:19", "is not an IPv4 address"},
      {"network { interfaces: \"10.0.0.1\" }\nhosts { name: \"a\" address: \"10.0.0.2\" }\n"
       "services { name: \"sim\" binary: \"direx-sim\" host: \"z\" }\n",
       ":3:44", "services[0].host = \"z\": no such host (hosts: a)"},
      {"hosts { name: \"a\" address: \"10.0.0.2\" }\n"
       "services { name: \"sim\" binary: \"direx-sim\" host: \"a\" }\n",
       ":2:44", "needs network.interfaces"},
      {"hosts { name: \"a/b\" address: \"10.0.0.2\" }\n", ":1:9", "one path component"},
      {"hosts { name: \"a\" address: \"10.0.0.2\" ssh_port: 70000 }\n", ":1:39", "must be in"},
      {"network { discovery_server: \"10.0.0.2:0\" }\n", ":1:11", "optional port"},
      {"discovery { start: true }\n", ":1:13", "network.discovery_server must give"},
  };
  for (size_t i = 0; i < cases.size(); ++i) {
    const std::string spec = (dir / ("bad" + std::to_string(i) + ".pbtxt")).string();
    std::ofstream(spec) << cases[i].text;
    Process direx(binary("direx"), {"run", spec, "--runs-dir", runs});
    EXPECT_EQ(direx.wait_exit(30s).value_or(-1), 2) << direx.describe();
    EXPECT_THAT(direx.stderr_text(), HasSubstr(spec + cases[i].where)) << cases[i].text;
    EXPECT_THAT(direx.stderr_text(), HasSubstr(cases[i].what)) << cases[i].text;
  }
  EXPECT_FALSE(fs::exists(runs));
}

TEST(Hosts, MultiHostEqualsSingleHost) {
  if (const std::string why = Skip(); !why.empty()) GTEST_SKIP() << why;
  const int domain = direx::testing::unique_domain_id();
  TestHosts hosts(domain);
  const std::string made = hosts.Make();
  ASSERT_EQ(made, "") << made;
  const std::string runs = (hosts.dir() / "runs").string();

  // This machine alone, loopback only (the default).
  std::vector<std::string> args = {"run", Spec()};
  for (const auto& a : Common(domain, runs, "3")) args.push_back(a);
  Process single(binary("direx"), args);
  ASSERT_EQ(single.wait_exit(240s).value_or(-1), 0) << single.describe();
  const fs::path single_dir = LastLine(single.stdout_text());

  // The captures: the machine's real interfaces, and the bridge as the control.
  std::vector<std::unique_ptr<Process>> real;
  std::vector<std::string> real_names;
  for (const std::string& name : InterfacesUp()) {
    if (name == "lo" || name.rfind("dx", 0) == 0) continue;  // ours, and other tests' hosts
    auto p = std::make_unique<Process>("/usr/bin/tcpdump",
                                       std::vector<std::string>{"-i", name, "-n", "-l", kRtps});
    if (!p->wait_for_stderr("listening on", 10s)) continue;  // e.g. no IPv4 there
    real.push_back(std::move(p));
    real_names.push_back(name);
  }
  Process bridge("/usr/bin/tcpdump", {"-i", hosts.Bridge(), "-n", "-l", kRtps});
  ASSERT_TRUE(bridge.wait_for_stderr("listening on", 10s)) << bridge.describe();

  // topic echo on this machine, a super-client of the discovery server on a,
  // waiting for the run's sensors from before the run starts.
  std::vector<std::string> echo_args = {"topic",
                                        "echo",
                                        "sensors",
                                        "--count",
                                        "3",
                                        "--wait",
                                        "240",
                                        "--set",
                                        "domain_id=" + std::to_string(domain),
                                        "--set",
                                        "partition=hosts-" + std::to_string(domain)};
  for (const std::string& s : hosts.Network(3)) echo_args.insert(echo_args.end(), {"--set", s});
  Process echo(binary("direx-monitor"), echo_args);

  args = {"run", Spec()};
  for (const auto& a : Common(domain, runs, "3")) args.push_back(a);
  for (const auto& a : hosts.Overrides(3)) args.push_back(a);
  Process multi(binary("direx"), args);
  const auto code = multi.wait_exit(300s);
  ASSERT_EQ(code.value_or(-1), 0) << multi.describe();
  const fs::path multi_dir = LastLine(multi.stdout_text());
  ASSERT_NE(single_dir, multi_dir);
  std::cerr << multi.stderr_text();

  EXPECT_EQ(echo.wait_exit(30s).value_or(-1), 0) << echo.describe();
  EXPECT_THAT(echo.stdout_text(), HasSubstr("\"robot_id\"")) << echo.describe();

  for (size_t i = 0; i < real.size(); ++i) {
    EXPECT_EQ(Captured(*real[i]), 0) << "RTPS on " << real_names[i] << ":\n"
                                     << real[i]->stdout_text();
  }
  EXPECT_GT(Captured(bridge), 0) << "no RTPS on the bridge: the capture would be blind";

  // Logs streamed back, files brought back, each host's spec kept.
  for (const char* log : {"sim.log", "controller.log", "monitor.log", "discovery-server.log"})
    EXPECT_TRUE(fs::exists(multi_dir / "logs" / log)) << log;
  EXPECT_THAT(Read(multi_dir / "logs" / "sim.log"), HasSubstr("direx-remote: "));
  for (const char* file : {"recording.mcap", "spec_a.pbtxt", "spec_b.pbtxt", "spec_c.pbtxt"})
    EXPECT_TRUE(fs::exists(multi_dir / file)) << file;
  EXPECT_THAT(Read(multi_dir / "spec_b.pbtxt"), HasSubstr("interfaces: \"" + hosts.Address(1)));
  // The work folders are gone from the hosts once their files are here.
  EXPECT_FALSE(fs::exists(hosts.dir() / "work_c"));

  ASSERT_TRUE(fs::exists(single_dir / "timeline_0.csv")) << single_dir;
  ASSERT_TRUE(fs::exists(multi_dir / "timeline_0.csv")) << multi_dir << "\n" << multi.stderr_text();
  EXPECT_FALSE(Read(multi_dir / "timeline_0.csv").empty());
  EXPECT_EQ(Read(single_dir / "timeline_0.csv"), Read(multi_dir / "timeline_0.csv"));
}

TEST(Hosts, LinkFailureNamesTheLostHostAndTheRecordingReadsBack) {
  if (const std::string why = Skip(); !why.empty()) GTEST_SKIP() << why;
  const int domain = direx::testing::unique_domain_id();
  TestHosts hosts(domain);
  const std::string made = hosts.Make();
  ASSERT_EQ(made, "") << made;
  const std::string runs = (hosts.dir() / "runs").string();
  constexpr double kLease = 3;
  // Long enough that the run is still going when the link goes down.
  std::vector<std::string> args = {"run", Spec()};
  for (const auto& a : Common(domain, runs, "100000")) args.push_back(a);
  for (const auto& a : hosts.Overrides(kLease)) args.push_back(a);
  Process direx(binary("direx"), args);
  ASSERT_TRUE(direx.wait_for_stderr("services ready", 180s)) << direx.describe();
  // Some of the run is recorded on c before the link to b goes.
  std::string out;
  ASSERT_TRUE(direx::testing::wait_until(
      [&] {
        return fs::exists(hosts.dir() / "work_c" / "recording.mcap") &&
               fs::file_size(hosts.dir() / "work_c" / "recording.mcap") > 20000;
      },
      30s))
      << direx.describe();
  const auto down = Clock::now();
  ASSERT_EQ(Sh("/usr/sbin/ip", {"link", "set", hosts.Veth(1, 0), "down"}, &out), 0) << out;
  ASSERT_TRUE(direx.wait_for_stderr("lost host b (" + hosts.Address(1) + ")", 20s))
      << direx.describe();
  const double seconds = std::chrono::duration<double>(Clock::now() - down).count();
  {
    std::istringstream err(direx.stderr_text());
    for (std::string line; std::getline(err, line);)
      if (line.find("lost host") != std::string::npos)
        std::cerr << line << "\n  (" << seconds << " s after the link went down)\n";
  }
  // The lease, plus the heartbeat period and the launcher's poll.
  EXPECT_LT(seconds, kLease + 2.5);
  EXPECT_THAT(direx.stderr_text(), HasSubstr("controller"));
  const auto code = direx.wait_exit(60s);
  ASSERT_TRUE(code.has_value()) << direx.describe();
  EXPECT_NE(*code, 0);
  const fs::path run_dir = LastLine(direx.stdout_text());
  // The recording came back from c and reads to its end.
  ASSERT_TRUE(fs::exists(run_dir / "recording.mcap")) << direx.describe();
  size_t sensors = 0;
  monitor::mcap::Reader reader((run_dir / "recording.mcap").string());
  reader.Scan([&](const monitor::mcap::Channel& channel, const monitor::mcap::Schema*,
                  const monitor::mcap::MessageView&) { sensors += channel.topic == "sensors"; });
  EXPECT_GT(sensors, 0u);  // as many as ran before the link went: 9 on a busy machine
  EXPECT_THAT(Read(run_dir / "services.json"), HasSubstr("lost host b"));
}

}  // namespace
}  // namespace direx
