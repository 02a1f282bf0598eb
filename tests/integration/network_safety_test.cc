// Nothing leaves loopback: while a ping/pong pair runs over DDS, a packet
// capture on every non-loopback interface sees no RTPS packet and no
// multicast. A positive control on `lo` shows that the capture filter does
// see direx traffic. Its domain comes from tests/support/domain.h. Needs tcpdump and
// root (installed by deploy/install.sh --with-test-tools); skipped otherwise.
#include <gtest/gtest.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <signal.h>
#include <unistd.h>

#include <set>

#include "tests/support/domain.h"
#include "tests/support/process.h"

namespace direx {
namespace {

using namespace std::chrono_literals;
using direx::testing::binary;
using direx::testing::Process;

// RTPS magic at the start of the UDP payload, or any multicast.
const std::string kFilter = "udp[8:4] = 0x52545053 or ip multicast";

std::set<std::string> interfaces_up() {
  std::set<std::string> names;
  ifaddrs* list = nullptr;
  if (getifaddrs(&list) != 0) return names;
  for (ifaddrs* i = list; i != nullptr; i = i->ifa_next) {
    if ((i->ifa_flags & IFF_UP) != 0) names.insert(i->ifa_name);
  }
  freeifaddrs(list);
  return names;
}

std::string tcpdump_path() {
  for (const char* p : {"/usr/bin/tcpdump", "/usr/sbin/tcpdump"}) {
    if (access(p, X_OK) == 0) return p;
  }
  return {};
}

// Packets captured, from tcpdump's closing statistics on stderr.
long captured(Process& capture) {
  capture.signal(SIGINT);
  capture.wait_exit(10s);
  const std::string err = capture.stderr_text();
  const auto at = err.find(" packets captured");
  if (at == std::string::npos) return -1;
  const auto start = err.rfind('\n', at);
  return std::stol(err.substr(start == std::string::npos ? 0 : start + 1, at));
}

void run_demo(int domain) {
  Process pong(binary("direx-demo-pong"), {"--domain", std::to_string(domain)});
  Process ping(binary("direx-demo-ping"),
               {"--domain", std::to_string(domain), "--set", "demo.messages=200"});
  ASSERT_EQ(ping.wait_exit(60s).value_or(-1), 0) << ping.describe();
  pong.signal(SIGTERM);
  pong.wait_exit(5s);
}

TEST(NetworkSafety, NoDdsTrafficLeavesLoopback) {
  const std::string tcpdump = tcpdump_path();
  if (tcpdump.empty() || geteuid() != 0) GTEST_SKIP() << "needs tcpdump and root";
  // Positive control: the filter sees direx discovery on lo.
  {
    Process lo(tcpdump, {"-i", "lo", "-n", "-l", kFilter});
    ASSERT_TRUE(lo.wait_for_stderr("listening on", 10s)) << lo.describe();
    run_demo(direx::testing::unique_domain_id());
    EXPECT_GT(captured(lo), 0) << "the capture filter saw no RTPS on lo: the check would be blind";
  }
  std::vector<std::unique_ptr<Process>> captures;
  std::vector<std::string> names;
  for (const auto& name : interfaces_up()) {
    // lo, and the private bridge and veths of tests/integration/hosts_test.cc
    // (its namespaces carry their own RTPS; it checks the real interfaces itself).
    if (name == "lo" || name.rfind("dx", 0) == 0) continue;
    auto p = std::make_unique<Process>(tcpdump,
                                       std::vector<std::string>{"-i", name, "-n", "-l", kFilter});
    if (!p->wait_for_stderr("listening on", 10s)) continue;  // e.g. an interface without IPv4
    captures.push_back(std::move(p));
    names.push_back(name);
  }
  if (captures.empty()) GTEST_SKIP() << "no non-loopback interface to watch";
  run_demo(direx::testing::unique_domain_id());
  for (size_t i = 0; i < captures.size(); ++i) {
    EXPECT_EQ(captured(*captures[i]), 0) << "DDS traffic on " << names[i] << ":\n"
                                         << captures[i]->stdout_text();
  }
}

}  // namespace
}  // namespace direx
