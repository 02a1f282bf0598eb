// `direx sweep --backend slurm` on a single-node Slurm that the test starts
// itself: munged, slurmctld and slurmd on localhost, with a munge key, a
// slurm.conf and state folders of its own in a temporary folder and free TCP
// ports on 127.0.0.1; every daemon is stopped at the end. A tiny sweep (2
// values x 2 seeds) runs as a job array throttled to 2 tasks at once and gives
// the same results.csv, byte for byte, as the local backend. Skipped when the
// Slurm or munge daemons are not installed (deploy/install.sh
// --with-test-tools installs them) or the test is not root.
// Its domain comes from tests/support/domain.h.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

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

std::string Read(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// A TCP port on 127.0.0.1 that nothing listens on now.
int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  socklen_t size = sizeof address;
  int port = -1;
  if (bind(fd, reinterpret_cast<sockaddr*>(&address), size) == 0 &&
      getsockname(fd, reinterpret_cast<sockaddr*>(&address), &size) == 0) {
    port = ntohs(address.sin_port);
  }
  close(fd);
  return port;
}

const char* const kDaemons[] = {"/usr/sbin/munged", "/usr/sbin/slurmctld", "/usr/sbin/slurmd",
                                "/usr/bin/sbatch", "/usr/bin/sinfo"};

// munged + slurmctld + slurmd, stopped (SIGTERM, in reverse order) when it goes.
class SingleNodeSlurm {
 public:
  explicit SingleNodeSlurm(const fs::path& dir) : dir_(dir) {
    fs::remove_all(dir);
    for (const char* sub : {"munge", "state", "spool"}) fs::create_directories(dir / sub);
    // munged wants its key readable by itself only, and its socket's folder
    // searchable by every client.
    fs::permissions(dir / "munge",
                    fs::perms::owner_all | fs::perms::group_exec | fs::perms::others_exec);
    {
      std::ofstream key(dir / "munge" / "munge.key", std::ios::binary);
      std::ifstream random("/dev/urandom", std::ios::binary);
      std::string bytes(1024, '\0');
      random.read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
      key << bytes;
    }
    fs::permissions(dir / "munge" / "munge.key", fs::perms::owner_read);
    const std::string socket = (dir / "munge" / "socket").string();
    daemons_.push_back(std::make_unique<Process>(
        "/usr/sbin/munged",
        std::vector<std::string>{"-F", "-f", "--key-file=" + (dir / "munge" / "munge.key").string(),
                                 "--socket=" + socket,
                                 "--pid-file=" + (dir / "munge" / "pid").string(),
                                 "--seed-file=" + (dir / "munge" / "seed").string(),
                                 "--log-file=" + (dir / "munge" / "log").string()},
        (dir / "munged.out").string()));
    ok_ = direx::testing::wait_until([&] { return fs::exists(socket); }, 20s);
    if (!ok_) return;
    const fs::path conf = dir / "slurm.conf";
    std::ofstream(conf)
        << "ClusterName=direxsweeptest\n"
           "SlurmctldHost=localhost(127.0.0.1)\n"
           "SlurmctldPort="
        << FreePort()
        << "\n"
           "SlurmdPort="
        << FreePort()
        << "\n"
           "SlurmUser=root\nSlurmdUser=root\n"
           "AuthType=auth/munge\nCredType=cred/munge\n"
           "AuthInfo=socket="
        << socket
        << "\n"
           "StateSaveLocation="
        << (dir / "state").string()
        << "\n"
           "SlurmdSpoolDir="
        << (dir / "spool").string()
        << "\n"
           "SlurmctldPidFile="
        << (dir / "slurmctld.pid").string()
        << "\n"
           "SlurmdPidFile="
        << (dir / "slurmd.pid").string()
        << "\n"
           "SlurmctldLogFile="
        << (dir / "slurmctld.log").string()
        << "\n"
           "SlurmdLogFile="
        << (dir / "slurmd.log").string()
        << "\n"
           // No cgroups in a container: plain process tracking.
           "ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n"
           "JobAcctGatherType=jobacct_gather/none\n"
           "AccountingStorageType=accounting_storage/none\nJobCompType=jobcomp/none\n"
           "MpiDefault=none\nSchedulerType=sched/builtin\n"
           // One CPU per task, so that two tasks share the node.
           "SelectType=select/cons_tres\nSelectTypeParameters=CR_CPU\n"
           "ReturnToService=2\n"
           "NodeName=localhost NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN\n"
           "PartitionName=direx Nodes=localhost Default=YES MaxTime=INFINITE State=UP\n";
    // The Slurm commands that the sweep runs read it from here.
    setenv("SLURM_CONF", conf.c_str(), 1);
    daemons_.push_back(std::make_unique<Process>(
        "/usr/sbin/slurmctld", std::vector<std::string>{"-D", "-i", "-f", conf.string()},
        (dir / "slurmctld.out").string()));
    daemons_.push_back(std::make_unique<Process>(
        "/usr/sbin/slurmd", std::vector<std::string>{"-D", "-N", "localhost", "-f", conf.string()},
        (dir / "slurmd.out").string()));
    ok_ = direx::testing::wait_until(
        [&] {
          Process sinfo("/usr/bin/sinfo", {"-h", "-o", "%T"});
          return sinfo.wait_exit(10s).value_or(-1) == 0 && sinfo.stdout_text().find("idle") == 0;
        },
        60s);
  }

  ~SingleNodeSlurm() {
    for (auto it = daemons_.rbegin(); it != daemons_.rend(); ++it) {
      (*it)->signal(SIGTERM);
      if (!(*it)->wait_exit(20s)) (*it)->signal(SIGKILL);
    }
    unsetenv("SLURM_CONF");
  }
  SingleNodeSlurm(const SingleNodeSlurm&) = delete;
  SingleNodeSlurm& operator=(const SingleNodeSlurm&) = delete;

  bool ok() const { return ok_; }
  std::string logs() const {
    return Read(dir_ / "munged.out") + Read(dir_ / "slurmctld.out") + Read(dir_ / "slurmd.out");
  }
  std::vector<int> pids() const {
    std::vector<int> out;
    for (const auto& d : daemons_) out.push_back(d->pid());
    return out;
  }

 private:
  fs::path dir_;
  std::vector<std::unique_ptr<Process>> daemons_;
  bool ok_ = false;
};

int Sweep(std::vector<std::string> args, std::string* log) {
  args.insert(args.begin(), "sweep");
  Process direx(binary("direx"), args);
  const auto code = direx.wait_exit(300s);
  *log = direx.stderr_text();
  EXPECT_TRUE(code.has_value()) << direx.describe();
  return code.value_or(-1);
}

TEST(SweepSlurm, AJobArrayGivesTheSameRowsAsTheLocalPool) {
  for (const char* daemon : kDaemons) {
    if (access(daemon, X_OK) != 0 || geteuid() != 0)
      GTEST_SKIP() << "needs root and " << daemon << " (deploy/install.sh --with-test-tools)";
  }
  const fs::path dir = ::testing::TempDir() + "sweep_slurm";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string spec = (dir / "sweep.pbtxt").string();
  std::ofstream(spec)
      << "name: \"slurm\"\nseed: 3\nduration_s: 1.5\n"
         "domain_id: "
      << direx::testing::unique_domain_id()
      << "\n"
         "robots { id: 0 kind: SPHERE }\n"
         "sim { sphere { angular_velocity_sensors: true } fixed_start: true }\n"
         "controller { form: MOTOR_SPACE drive_motors: true\n"
         "  noise { kind: COLORED_UNIFORM strength: 0.1 tau: 0.25 } }\n"
         "sweep {\n"
         "  axes { path: \"controller.noise.strength\" values: \"0.05\" values: \"0.2\" }\n"
         "  repeats: 2\n"
         "  slurm { throttle: 2 time_limit: \"00:05:00\" }\n"
         "}\n";
  std::vector<int> daemons;
  {
    SingleNodeSlurm slurm(dir / "cluster");
    ASSERT_TRUE(slurm.ok()) << slurm.logs();
    daemons = slurm.pids();
    std::string log;
    ASSERT_EQ(Sweep({spec, "--out", (dir / "slurm").string(), "--backend", "slurm"}, &log), 0)
        << log << slurm.logs();
    EXPECT_THAT(log, HasSubstr("4 to run on Slurm, 2 at once"));
  }
  // Every daemon is gone.
  for (int pid : daemons) EXPECT_NE(kill(pid, 0), 0) << "daemon " << pid << " still runs";
  EXPECT_THAT(Read(dir / "slurm" / "slurm" / "sweep.sbatch"), HasSubstr("#SBATCH --array=0-3%2\n"));
  EXPECT_THAT(Read(dir / "slurm" / "slurm" / "sweep.sbatch"),
              HasSubstr("#SBATCH --time=00:05:00\n"));
  EXPECT_THAT(Read(dir / "slurm" / "slurm" / "task-3.out"), HasSubstr(" ok (exit 0"));

  std::string log;
  ASSERT_EQ(Sweep({spec, "--out", (dir / "local").string(), "--jobs", "2"}, &log), 0) << log;
  const std::string local = Read(dir / "local" / "results.csv");
  EXPECT_EQ(std::count(local.begin(), local.end(), '\n'), 5);
  EXPECT_EQ(Read(dir / "slurm" / "results.csv"), local);
  EXPECT_EQ(Read(dir / "slurm" / "summary.csv"), Read(dir / "local" / "summary.csv"));
}

}  // namespace
}  // namespace direx
