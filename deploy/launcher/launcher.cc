// direx: the local launcher. `direx run SPEC` loads the spec, wires the run
// (every service describes its topics for this spec; a subscription that
// nobody publishes, or a type or QoS that cannot match, refuses the run with
// exit 2 before any folder exists), starts the services as processes over DDS
// or, with --in-process, as components of one direx-node on the in-memory bus,
// holds the time driver until every reader has matched its writers (the start
// barrier), supervises them with a progress line, stops everything at the end
// time or on Ctrl-C, and leaves runs/<run-id>/ with the resolved spec, logs,
// the recording and the monitor's report and behaviour summary. `direx sweep
// SPEC` runs many such runs (deploy/sweep/runner.h). Services placed on other
// hosts (ExperimentSpec.hosts) run there over ssh (deploy/launcher/remote.h);
// their logs stream back as they run and their files come back at the end.
#include <signal.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

#include "deploy/launcher/remote.h"
#include "deploy/launcher/restart.h"
#include "deploy/launcher/wiring.h"
#include "deploy/security/security_cli.h"
#include "deploy/sweep/command.h"
#include "direx/idl/health.pb.h"
#include "direx/idl/sim_control.pb.h"
#include "services/runtime/core_topics.h"
#include "services/runtime/dds_bus.h"
#include "services/runtime/process.h"
#include "services/runtime/security.h"
#include "services/runtime/service.h"
#include "services/runtime/shm_clean.h"
#include "services/runtime/spec.h"
#include "services/runtime/topic.h"

namespace fs = std::filesystem;

namespace direx::launch {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

struct Options {
  std::string spec_path;
  std::vector<std::string> overrides;
  std::string runs_dir = "runs";
  std::optional<double> duration;
  bool quiet = false;
  bool in_process = false;
  bool check = false;  // stop after the checks, before any folder exists
  std::string ssh_identity, ssh_known_hosts;
};

// One process of a distributed run: a placement of one service.
struct Planned {
  Placement placement;
  std::string binary;             // path
  std::vector<std::string> args;  // without --spec
  std::vector<uint32_t> robots;
  std::string host;       // a name in spec.hosts; empty = this machine
  RestartPolicy restart;  // the service's own (DEFAULT: the run's)
};

std::string SelfDir() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return ec ? "." : self.parent_path().string();
}

std::string LocalHostName() {
  char buffer[256] = {0};
  gethostname(buffer, sizeof(buffer) - 1);
  return buffer;
}

// `name` in PATH, or empty.
std::string FindInPath(const std::string& name) {
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path != nullptr ? path : "/usr/bin:/bin");
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    const std::string candidate = (dir.empty() ? "." : dir) + "/" + name;
    if (access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return {};
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string RunIdOf(const ExperimentSpec& spec) {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  std::ostringstream id;
  id << (spec.name().empty() ? "run" : spec.name()) << "-" << std::put_time(&utc, "%Y%m%d-%H%M%S")
     << "-s" << spec.seed();
  return id.str();
}

// The services of a run: the spec's list, or the default experiment's. The
// recorder comes first and, as services stop in reverse order, stops last.
std::vector<ServiceLaunch> ServicesOf(const ExperimentSpec& spec) {
  std::vector<ServiceLaunch> services(spec.services().begin(), spec.services().end());
  if (!services.empty()) return services;
  auto add = [&](const char* name, const char* binary, const char* arg) {
    ServiceLaunch s;
    s.set_name(name);
    s.set_binary(binary);
    if (arg != nullptr) s.add_args(arg);
    services.push_back(s);
  };
  add("monitor", "direx-monitor", "record");
  add("controller", "direx-controller", nullptr);
  add("sim", "direx-sim", nullptr);
  return services;
}

std::string Joined(const std::vector<uint32_t>& ids) {
  std::string list;
  for (uint32_t r : ids) list += (list.empty() ? "" : ",") + std::to_string(r);
  return list;
}

// One placement per instance; robots split round robin between instances.
std::vector<Planned> PlanOf(const ExperimentSpec& spec, const std::string& bin_dir) {
  std::vector<Planned> plan;
  for (const ServiceLaunch& s : ServicesOf(spec)) {
    const uint32_t instances = std::max<uint32_t>(1, s.instances());
    std::vector<uint32_t> all(s.robots().begin(), s.robots().end());
    if (instances > 1 && all.empty()) {
      for (const auto& r : spec.robots()) all.push_back(r.id());
    }
    for (uint32_t i = 0; i < instances; ++i) {
      Planned p;
      p.placement.name = instances > 1 ? s.name() + "-" + std::to_string(i) : s.name();
      p.binary = bin_dir + "/" + s.binary();
      p.host = s.host();
      p.restart = s.restart();
      p.args.assign(s.args().begin(), s.args().end());
      for (size_t k = i; k < all.size(); k += instances) p.robots.push_back(all[k]);
      if (instances == 1) p.robots = all;
      if (!p.robots.empty()) p.args.insert(p.args.end(), {"--robots", Joined(p.robots)});
      plan.push_back(std::move(p));
    }
  }
  return plan;
}

// The launcher's own endpoints: it sends the start signal and reads health.
Placement LauncherPlacement() {
  Placement self;
  self.name = "launcher";
  for (const auto& [name, publishes] :
       {std::pair<const char*, bool>{"sim_control", true}, {"health", false}}) {
    const TopicSpec t = core_topic(name);
    self.endpoints.push_back(
        {t.name, t.type, std::string(to_string(t.qos)), publishes, t.exclusive_ownership, false});
  }
  return self;
}

// Fills each placement from `binary args --spec SPEC --describe`; an error
// message if one fails.
std::string DescribeAll(std::vector<Planned>& plan, const std::string& spec_file) {
  for (Planned& p : plan) {
    if (g_stop) return {};
    if (!fs::exists(p.binary)) return "service '" + p.placement.name + "': no binary " + p.binary;
    std::vector<std::string> args = p.args;
    args.insert(args.end(), {"--spec", spec_file, "--describe"});
    Process describe(p.binary, args);
    const auto code = describe.wait_exit(20s);
    if (!code || *code != 0) {
      return "service '" + p.placement.name + "': `" + p.binary +
             " --describe` failed: " + describe.describe();
    }
    try {
      ParseDescribe(describe.stdout_text(), p.placement);
    } catch (const std::exception& e) {
      return "service '" + p.placement.name + "': " + e.what();
    }
  }
  return "";
}

// The in-process placement: one direx-node with every component in plan order.
Planned NodeOf(const std::vector<Planned>& plan, const std::string& bin_dir, std::string* error) {
  Planned node;
  node.placement.name = "node";
  node.binary = bin_dir + "/direx-node";
  for (const Planned& p : plan) {
    if (!p.host.empty()) {
      *error = "service '" + p.placement.name + "' is placed on host '" + p.host +
               "'; --in-process runs every component on this machine";
      return node;
    }
    if (p.placement.component.empty()) {
      *error = "service '" + p.placement.name +
               "' is not a component; --in-process runs only "
               "components (recorder, controller, sim)";
      return node;
    }
    std::string arg = p.placement.component + "=" + p.placement.name;
    if (!p.robots.empty()) arg += ":" + Joined(p.robots);
    node.args.insert(node.args.end(), {"--component", arg});
  }
  return node;
}

class Run {
 public:
  Run(ExperimentSpec spec, std::string run_dir, bool quiet)
      : spec_(std::move(spec)), run_dir_(std::move(run_dir)), quiet_(quiet) {}

  // The launcher's participant; false (with a message) if it cannot be made.
  bool Connect();
  // Empty if no other run's service is on this domain and partition, else a
  // sentence naming them. Waits up to `wait` for discovery.
  std::string OtherRunOnThePartition(std::chrono::milliseconds wait);
  int Execute(const std::vector<Planned>& plan, bool in_process, const std::string& bin_dir);

 private:
  struct Child {
    std::string name;
    bool drives_time = false;
    std::unique_ptr<Process> process;
    std::string host;  // a name in spec.hosts; empty = this machine
    std::string log;
    // "hostname:pid" of the service, as its heartbeats name it (a remote
    // one's from the `direx-remote:` line of its log; remote.h).
    std::string key;
    bool reports_health = true;  // false: the discovery server
    bool lost = false;           // its host was lost: not waited for at the stop
    // Supervision (restart.h): how it was started, to start it again.
    std::string program;
    std::vector<std::string> args;
    std::optional<RestartBudget> budget;  // none for the time driver
    bool drives_motors = false;           // publishes `motors`
    Clock::time_point started;            // its current process
    size_t log_offset = 0;                // where its current process's log begins
    bool down = false;                    // failed; restarts at restart_at
    Clock::time_point restart_at;
    bool awaiting_ready = false;  // restarted, not READY yet
    size_t outage = 0;            // its current outage in outages_
    bool shm_off = false;         // restarted without shared memory (Relaunch)
  };
  // One failure of a service and its restart, for the log and services.json.
  struct Outage {
    std::string name;
    int pid = 0;
    int status = 0;
    uint32_t restart = 0;     // 1 for its first restart
    double died_s = 0;        // wall seconds since the run's loop began
    uint64_t died_steps = 0;  // the sim's steps then, from its last heartbeat
    double delay_s = 0;
    double restarted_s = -1;  // -1: not restarted (the run ended first)
    int new_pid = 0;
    double ready_s = -1;
    uint64_t ready_steps = 0;
  };

  int PrepareHosts();
  int StartDiscoveryServer();
  void BringBack();
  std::unique_ptr<Process> Launch(const std::string& host, const std::string& program,
                                  const std::vector<std::string>& args, const std::string& log);
  bool KeyOf(Child& c);
  std::string Where(const Child& c) const;
  const Child* LostHost(double lease_s, double* silent_s);
  void MarkLost(const std::string& host);

  int Start(const std::vector<Planned>& plan, const std::string& spec_file);
  int Barrier(const std::vector<Planned>& plan);
  int Supervise(bool in_process, const std::string& time_driver);
  int StopAll(const std::string& why);
  void Summarise(double wall_s, const std::string& bin_dir);
  void WriteServices(double wall_s, const std::string& outcome);
  bool IsReady(Child& c);
  int Failed(const Child& c, const std::string& when);
  // Supervision: a failed child, its restart when due, its READY again.
  bool Restartable(Child& c, int status);
  void Relaunch(Child& c);
  void ResumeIfWhole();
  double SinceLoop() const;
  nlohmann::json OutagesJson() const;
  std::map<std::string, Health> HealthByName();
  uint64_t SimSteps(bool in_process, const std::string& time_driver);
  // The time driver's last heartbeat (STOPPING) holds its final step count and may
  // come after its process ended: waits for it, up to 3 s, if the driver was seen.
  void AwaitFinalHeartbeat();

  ExperimentSpec spec_;
  std::string run_dir_;
  bool quiet_;
  std::unique_ptr<Bus> bus_;
  std::unique_ptr<Subscriber<Health>> health_;
  std::unique_ptr<Publisher<SimControl>> control_;
  std::mutex health_mutex_;
  std::map<int, Health> health_by_pid_;
  std::map<std::string, Health> health_by_key_;  // "hostname:pid"
  std::map<std::string, Clock::time_point> seen_;
  std::vector<Child> children_;
  std::map<std::string, RemoteHost> hosts_;  // the hosts this run uses
  std::set<std::string> lost_hosts_;
  Clock::time_point loop_start_, loop_end_;
  std::string outcome_ = "completed";
  std::vector<Outage> outages_;
  std::string time_driver_;
  bool paused_for_restart_ = false;  // lock-step: the sim holds while a driver is down
  bool in_process_ = false;
  std::vector<Expectation> expected_;  // the start barrier's, for a restart in lock-step
  double driver_died_s_ = 0;           // the last failure of a driver that paused the sim
};

bool Run::Connect() {
  DdsOptions options;
  options.domain_id = spec_.domain_id();
  options.partition = spec_.partition();
  options.network = spec_.network();
  options.participant_name = "direx-launcher@" + std::to_string(getpid());
  try {
    options.security = resolved_security(spec_.security(), "direx-launcher");
    bus_ = make_dds_bus(options);
  } catch (const std::exception& e) {
    std::cerr << "direx: error: " << e.what() << std::endl;
    return false;
  }
  health_ = std::make_unique<Subscriber<Health>>(
      *bus_, core_topic("health"), [this](const Health& h, const SampleInfo&) {
        std::lock_guard<std::mutex> lock(health_mutex_);
        health_by_pid_[static_cast<int>(h.pid())] = h;
        const std::string key = h.host() + ":" + std::to_string(h.pid());
        health_by_key_[key] = h;
        seen_[key] = Clock::now();
      });
  control_ = std::make_unique<Publisher<SimControl>>(*bus_, core_topic("sim_control"));
  return true;
}

std::string Run::OtherRunOnThePartition(std::chrono::milliseconds wait) {
  const auto deadline = Clock::now() + wait;
  while (Clock::now() < deadline && health_->reader().matched_writers() == 0 && !g_stop) {
    std::this_thread::sleep_for(20ms);
  }
  if (health_->reader().matched_writers() == 0) return {};
  // Their heartbeats name them (transient local: the last ones arrive on match). Only
  // a service that writes sensors or motor commands makes another run: tools that
  // watch a partition (the bridge, topic echo) may be there before the run starts.
  auto drives = [](const Health& h) {
    for (const EndpointMatch& e : h.endpoints()) {
      if (e.writer() &&
          (e.topic() == "sensors" || e.topic() == "motors" || e.topic() == "exploration"))
        return true;
    }
    return false;
  };
  std::set<std::string> names;
  const auto named = Clock::now() + 2s;
  while (names.empty() && Clock::now() < named) {
    {
      std::lock_guard<std::mutex> lock(health_mutex_);
      for (const auto& [pid, h] : health_by_pid_)
        if (drives(h)) names.insert(h.instance().empty() ? h.service() : h.instance());
    }
    std::this_thread::sleep_for(20ms);
  }
  if (names.empty()) return {};
  std::string list;
  for (const std::string& n : names) list += (list.empty() ? "" : ", ") + n;
  return std::to_string(names.size()) +
         " service(s) of another run already drive robots on domain " +
         std::to_string(spec_.domain_id()) + ", partition \"" + spec_.partition() + "\"" +
         (list.empty() ? "" : " (" + list + ")") +
         ": two runs there would read each other's data; stop it, or set another domain_id or "
         "partition";
}

std::string Run::Where(const Child& c) const {
  if (c.host.empty()) return c.name;
  return c.name + " on host " + c.host + " (" + hosts_.at(c.host).spec.address() + ")";
}

bool Run::KeyOf(Child& c) {
  if (!c.key.empty()) return true;
  if (c.host.empty()) {
    c.key = LocalHostName() + ":" + std::to_string(c.process->pid());
    return true;
  }
  std::string hostname;
  int pid = 0;
  const std::string log = ReadText(c.log);
  if (!parse_remote_line(log.substr(std::min(c.log_offset, log.size())), &hostname, &pid))
    return false;
  c.key = hostname + ":" + std::to_string(pid);
  return true;
}

// A local program, or one on `host` over ssh under the stdin watchdog (remote.h).
std::unique_ptr<Process> Run::Launch(const std::string& host, const std::string& program,
                                     const std::vector<std::string>& args, const std::string& log) {
  if (host.empty()) return std::make_unique<Process>(program, args, log);
  const RemoteHost& h = hosts_.at(host);
  static const std::string ssh = FindInPath("ssh");
  return std::make_unique<Process>(ssh.empty() ? "/usr/bin/ssh" : ssh,
                                   ssh_args(h, remote_service_command(h, program, args)), log,
                                   true);
}

// `ssh ARGS COMMAND` as one line for /bin/sh.
std::string SshLine(const RemoteHost& host, const std::string& command) {
  std::string line = "ssh";
  for (const std::string& a : ssh_args(host, command)) line += " " + shell_quote(a);
  return line;
}

// Each host gets its work folder and its spec (spec_<host>.pbtxt, also kept
// in the run folder); a host that ssh cannot reach fails the run here.
int Run::PrepareHosts() {
  std::vector<std::pair<std::string, std::unique_ptr<Process>>> sends;
  for (const auto& [name, host] : hosts_) {
    const std::string file = "spec_" + name + ".pbtxt";
    std::ofstream(run_dir_ + "/" + file) << to_text(spec_for_host(spec_, host));
    const std::string command =
        "exec " +
        SshLine(host, "mkdir -p " + shell_quote(host.work_dir) + " && cat > " +
                          shell_quote(host.work_dir + "/" + file)) +
        " < " + shell_quote(run_dir_ + "/" + file);
    sends.emplace_back(
        name, std::make_unique<Process>("/bin/sh", std::vector<std::string>{"-c", command}));
  }
  int result = 0;
  for (auto& [name, send] : sends) {
    const auto code = send->wait_exit(60s);
    if (!code || *code != 0) {
      std::cerr << "direx: error: cannot reach host " << name << " (" << hosts_.at(name).destination
                << ") over ssh: " << (code ? "exit " + std::to_string(*code) : "timed out") << "\n"
                << send->stderr_text();
      result = 1;
    }
  }
  return g_stop ? 130 : result;
}

// `fast-discovery-server -i 0` at network.discovery_server, on this machine
// or a host; it stops after every service (it is the first child).
int Run::StartDiscoveryServer() {
  if (!spec_.discovery().start()) return 0;
  const std::string& server = spec_.network().discovery_server();
  const size_t colon = server.find(':');
  const std::string address = server.substr(0, colon);
  const std::string port = colon == std::string::npos ? "11811" : server.substr(colon + 1);
  const std::string host = spec_.discovery().host();
  std::string program = "fast-discovery-server";
  if (host.empty()) {
    program = FindInPath(program);
    if (program.empty()) {
      std::cerr << "direx: error: discovery.start: no fast-discovery-server in PATH (Debian "
                   "package fastdds-tools)"
                << std::endl;
      return 1;
    }
  }
  Child c;
  c.name = "discovery-server";
  c.host = host;
  c.log = run_dir_ + "/logs/discovery-server.log";
  c.reports_health = false;
  c.process = Launch(host, program, {"-i", "0", "-l", address, "-p", port}, c.log);
  children_.push_back(std::move(c));
  return 0;
}

// The files that the services of each host wrote in its work folder come into
// the run folder; the work folder is removed once they are here.
void Run::BringBack() {
  // All hosts at once: each is a few ssh connections.
  const auto started = Clock::now();
  std::vector<std::pair<std::string, std::unique_ptr<Process>>> fetches;
  for (const auto& [name, host] : hosts_) {
    if (lost_hosts_.count(name)) {
      std::cerr << "direx: the files of host " << name << " were not brought back (the host "
                << "was lost); they stay in " << host.work_dir << " there" << std::endl;
      continue;
    }
    // The work folder goes once its files are here.
    const std::string command = SshLine(host, "tar -C " + shell_quote(host.work_dir) + " -cf - .") +
                                " | tar -C " + shell_quote(run_dir_) + " -xf - && exec " +
                                SshLine(host, "rm -rf " + shell_quote(host.work_dir));
    fetches.emplace_back(
        name, std::make_unique<Process>("/bin/sh", std::vector<std::string>{"-c", command}));
  }
  for (auto& [name, fetch] : fetches) {
    const auto code = fetch->wait_exit(5min);
    if (!code || *code != 0) {
      std::cerr << "direx: could not bring back the files of host " << name << " from "
                << hosts_.at(name).work_dir << ":\n"
                << fetch->stderr_text();
    }
  }
  if (!fetches.empty()) {
    std::cerr << "direx: brought back the files of " << fetches.size() << " host(s) in "
              << std::fixed << std::setprecision(1)
              << std::chrono::duration<double>(Clock::now() - started).count() << " s"
              << std::defaultfloat << std::endl;
  }
}

// A remote service whose heartbeats stopped for longer than the participant
// lease (its host or the link to it is gone), or nullptr.
const Run::Child* Run::LostHost(double lease_s, double* silent_s) {
  std::lock_guard<std::mutex> lock(health_mutex_);
  for (const Child& c : children_) {
    if (c.host.empty() || !c.reports_health || c.lost || c.key.empty() || c.down ||
        c.awaiting_ready)
      continue;
    const auto seen = seen_.find(c.key);
    if (seen == seen_.end()) continue;
    const double silent = std::chrono::duration<double>(Clock::now() - seen->second).count();
    if (silent > lease_s) {
      *silent_s = silent;
      return &c;
    }
  }
  return nullptr;
}

void Run::MarkLost(const std::string& host) {
  lost_hosts_.insert(host);
  for (Child& c : children_)
    if (c.host == host) c.lost = true;
}

// A child that ended before the run started: its status and log, then stop the rest.
int Run::Failed(const Child& c, const std::string& when) {
  std::cerr << "direx: error: " << Where(c) << " " << when << " with "
            << c.process->wait_exit(1s).value_or(-1) << "; last lines of its log:\n"
            << c.process->tail(15);
  StopAll("a service failed");
  return 1;
}

bool Run::IsReady(Child& c) {
  if (!KeyOf(c)) return false;
  std::lock_guard<std::mutex> lock(health_mutex_);
  const auto h = health_by_key_.find(c.key);
  return h != health_by_key_.end() && h->second.state() == Health::READY;
}

std::map<std::string, Health> Run::HealthByName() {
  std::map<std::string, Health> out;
  for (Child& c : children_) KeyOf(c);
  std::lock_guard<std::mutex> lock(health_mutex_);
  for (const Child& c : children_) {
    const auto h = health_by_key_.find(c.key);
    if (!c.key.empty() && h != health_by_key_.end()) out[c.name] = h->second;
  }
  return out;
}

// Services start in plan order, each once the previous one reports READY.
int Run::Start(const std::vector<Planned>& plan, const std::string& spec_file) {
  for (const Planned& p : plan) {
    std::vector<std::string> args = p.args;
    std::string program = p.binary;
    if (p.host.empty()) {
      args.insert(args.end(), {"--spec", spec_file});
    } else {
      const RemoteHost& h = hosts_.at(p.host);
      args.insert(args.end(), {"--spec", h.work_dir + "/spec_" + p.host + ".pbtxt"});
      program = h.bin_dir + "/" + fs::path(p.binary).filename().string();
    }
    if (p.placement.drives_time && p.placement.name != "node") args.push_back("--wait-for-start");
    // The node starts at once (no barrier), so its short runs can end before the
    // launcher's health reader matched: it waits for that reader, so that its last
    // heartbeat (the sim's final step count, services.json sim_steps) arrives.
    if (p.placement.name == "node") args.push_back("--wait-for-observer");
    Child c;
    c.name = p.placement.name;
    c.drives_time = p.placement.drives_time;
    c.host = p.host;
    c.log = run_dir_ + "/logs/" + p.placement.name + ".log";
    c.program = program;
    c.args = args;
    if (!p.placement.drives_time) c.budget.emplace(resolved_restart(spec_, p.restart));
    for (const Endpoint& e : p.placement.endpoints)
      if (e.publishes && e.topic == "motors") c.drives_motors = true;
    c.started = Clock::now();
    c.process = Launch(p.host, program, args, c.log);
    children_.push_back(std::move(c));
    Child& child = children_.back();
    const auto deadline = Clock::now() + 30s;
    while (!IsReady(child)) {
      if (g_stop) return StopAll("interrupted") > 0 ? 1 : 130;
      if (!child.process->running()) {
        // A time driver may finish a short run before its READY heartbeat reached us.
        if (child.drives_time && child.process->wait_exit(1s).value_or(-1) == 0) break;
        return Failed(child, "exited during start-up");
      }
      if (Clock::now() > deadline) {
        std::cerr << "direx: error: " << Where(child)
                  << " did not report READY within 30 s; last lines of its log:\n"
                  << child.process->tail(15);
        StopAll("start-up timeout");
        return 1;
      }
      std::this_thread::sleep_for(5ms);
    }
  }
  return 0;
}

// Nothing drives time until every endpoint has matched the peers the wiring
// expects; then the start signal goes to every time driver.
int Run::Barrier(const std::vector<Planned>& plan) {
  std::vector<Placement> placements{LauncherPlacement()};
  size_t drivers = 0;
  for (const Planned& p : plan) {
    placements.push_back(p.placement);
    drivers += p.placement.drives_time ? 1 : 0;
  }
  const std::vector<Expectation> expected = ExpectedMatches(placements);
  expected_ = expected;
  const auto deadline = Clock::now() + 30s;
  std::vector<std::string> pending;
  while (true) {
    std::map<std::string, Health> health = HealthByName();
    add_endpoints(bus_->local_endpoints(), health["launcher"]);
    pending = Unmatched(expected, health);
    if (pending.empty()) break;
    if (g_stop) return StopAll("interrupted") > 0 ? 1 : 130;
    for (const Child& c : children_) {
      if (!c.process->running()) return Failed(c, "exited before the start");
    }
    if (Clock::now() > deadline) {
      std::cerr << "direx: error: the services did not all match within 30 s:\n";
      for (const std::string& p : pending) std::cerr << "  " << p << "\n";
      StopAll("start barrier timeout");
      return 1;
    }
    std::this_thread::sleep_for(5ms);
  }
  if (drivers > 0) {
    SimControl go;
    go.set_command(SimControl::RESUME);
    control_->publish(go);
  }
  return 0;
}

void Run::AwaitFinalHeartbeat() {
  const std::string owner = in_process_ ? "node" : time_driver_;
  const auto deadline = Clock::now() + 3s;
  while (true) {
    const auto health = HealthByName();
    const auto h = health.find(owner);
    if (h == health.end() || h->second.state() == Health::STOPPING || Clock::now() > deadline)
      return;
    std::this_thread::sleep_for(20ms);
  }
}

uint64_t Run::SimSteps(bool in_process, const std::string& time_driver) {
  const std::string key = in_process ? time_driver + ".steps" : "steps";
  const std::string owner = in_process ? "node" : time_driver;
  const auto health = HealthByName();
  const auto h = health.find(owner);
  if (h == health.end()) return 0;
  const auto c = h->second.counters().find(key);
  return c == h->second.counters().end() ? 0 : c->second;
}

int Run::Supervise(bool in_process, const std::string& time_driver) {
  loop_start_ = Clock::now();
  time_driver_ = time_driver;
  const double dt = spec_.sim().control_dt() > 0 ? spec_.sim().control_dt() : 0.01;
  const bool tty = isatty(STDERR_FILENO) != 0;
  auto last_print = Clock::now() - 10s;
  auto last_progress = Clock::now();
  uint64_t last_steps = 0, printed_steps = 0;
  std::string why = "end time reached";
  int code = 0;
  // Heartbeats come at 1 Hz: a lease below 2.5 s would see a late one as a loss.
  const double lease_s = std::max(2.5, resolved_network(spec_.network()).participant_lease_s());
  while (true) {
    const uint64_t steps = SimSteps(in_process, time_driver);
    if (steps > last_steps) {
      last_steps = steps;
      last_progress = Clock::now();
    }
    const double t = static_cast<double>(steps) * dt;
    if (!quiet_ && Clock::now() - last_print > (tty ? 500ms : 5000ms)) {
      const double interval = std::chrono::duration<double>(Clock::now() - last_print).count();
      const double rtf =
          interval < 60 ? static_cast<double>(steps - printed_steps) * dt / interval : 0;
      last_print = Clock::now();
      printed_steps = steps;
      std::ostringstream line;
      line << std::fixed << std::setprecision(1) << "t=" << t << "/" << spec_.duration_s()
           << " s  rtf=" << rtf << "x";
      std::cerr << (tty ? "\r" : "") << line.str() << (tty ? "   " : "\n") << std::flush;
    }
    if (g_stop) {
      why = "interrupted";
      code = 130;
      break;
    }
    double silent_s = 0;
    if (const Child* silent = LostHost(lease_s, &silent_s)) {
      // The host (or the link to it) is gone: name the host and all it ran.
      const std::string host = silent->host;
      std::string names;
      for (const Child& c : children_)
        if (c.host == host) names += (names.empty() ? "" : ", ") + c.name;
      std::ostringstream line;
      line << "lost host " << host << " (" << hosts_.at(host).spec.address()
           << "): " << silent->name << " sent no heartbeat for " << std::fixed
           << std::setprecision(1) << silent_s << " s (participant lease " << lease_s
           << " s); lost there: " << names;
      std::cerr << "\ndirex: error: " << line.str() << std::endl;
      MarkLost(host);
      why = "lost host " + host;
      code = 1;
      break;
    }
    // Restarts that are due, and restarted services that are READY again.
    for (Child& c : children_) {
      if (c.down && Clock::now() >= c.restart_at) Relaunch(c);
      if (c.awaiting_ready && !c.down && c.process->running() && IsReady(c)) {
        c.awaiting_ready = false;
        Outage& o = outages_[c.outage];
        o.ready_s = SinceLoop();
        o.ready_steps = SimSteps(in_process, time_driver);
        std::cerr << "\ndirex: restart: " << Where(c) << " is READY again (pid " << o.new_pid
                  << "), " << std::fixed << std::setprecision(2) << o.ready_s - o.died_s
                  << " s after it failed" << std::defaultfloat << std::endl;
      }
    }
    ResumeIfWhole();
    Child* dead = nullptr;
    for (Child& c : children_) {
      if (!c.down && !c.process->running()) dead = &c;
    }
    if (dead != nullptr && !dead->host.empty() &&
        dead->process->wait_exit(1s).value_or(-1) == 255) {
      // ssh's own status: the connection broke (ServerAliveInterval), not the service.
      const std::string host = dead->host;
      std::string names;
      for (const Child& c : children_)
        if (c.host == host) names += (names.empty() ? "" : ", ") + c.name;
      std::cerr << "\ndirex: error: lost host " << host << " (" << hosts_.at(host).spec.address()
                << "): the ssh connection of " << dead->name << " broke; lost there: " << names
                << "\n"
                << dead->process->tail(5);
      MarkLost(host);
      why = "lost host " + host;
      code = 1;
      break;
    }
    if (dead != nullptr) {
      // A time driver that ends by itself with success (the sim at its end
      // time) ends the run; a service with restarts left starts again; any
      // other exit is a failure.
      const int status = dead->process->wait_exit(1s).value_or(-1);
      if (status == 0 && dead->drives_time) {
        why = dead->name + " finished";
        break;
      }
      if (Restartable(*dead, status)) continue;
      std::cerr << "\ndirex: error: " << Where(*dead) << " exited with status " << status
                << "; last lines of its log:\n"
                << dead->process->tail(15);
      why = dead->name + " died";
      code = 1;
      break;
    }
    if (paused_for_restart_) last_progress = Clock::now();  // the sim holds on purpose
    if (Clock::now() - last_progress > 30s && !time_driver.empty()) {
      std::cerr << "\ndirex: error: simulated time stuck at " << t << " s for 30 s" << std::endl;
      why = "no progress";
      code = 1;
      break;
    }
    std::this_thread::sleep_for(20ms);
  }
  loop_end_ = Clock::now();
  outcome_ = why;
  const int failures = StopAll(why);
  return code == 0 && failures > 0 ? 1 : code;
}

double Run::SinceLoop() const {
  return std::chrono::duration<double>(Clock::now() - loop_start_).count();
}

std::string StatusText(int status) {
  if (status > 128 && status < 128 + 65) {
    const char* name = sigabbrev_np(status - 128);
    return "signal " + std::to_string(status - 128) + " (SIG" + (name ? name : "?") + ")";
  }
  return "status " + std::to_string(status);
}

// A failed child with restarts left is marked down and restarts after its
// back-off (restart.h); in lock-step the sim holds (PAUSE) while a writer of
// `motors` is down. False: its exit ends the run.
bool Run::Restartable(Child& c, int status) {
  if (!c.budget || status == 0 || c.lost) return false;
  const double ran = std::chrono::duration<double>(Clock::now() - c.started).count();
  const std::optional<double> delay = c.budget->next_delay(ran);
  if (!delay) {
    if (c.budget->rule().on_failure) {
      std::cerr << "\ndirex: error: " << Where(c) << " failed again after " << c.budget->restarts()
                << " restart(s) (restart.max_restarts)" << std::endl;
    }
    return false;
  }
  Outage o;
  o.name = c.name;
  o.pid = c.process->pid();
  o.status = status;
  o.restart = c.budget->restarts();
  o.died_s = SinceLoop();
  o.died_steps = SimSteps(false, time_driver_);
  o.delay_s = *delay;
  std::cerr << "\ndirex: restart: " << Where(c) << " (pid " << o.pid << ") ended with "
            << StatusText(status) << " at " << std::fixed << std::setprecision(2) << o.died_s
            << " s (sim step about " << o.died_steps << "); restart " << o.restart << " of "
            << c.budget->rule().max_restarts << " in " << *delay << " s" << std::defaultfloat
            << "\n"
            << c.process->tail(3) << std::flush;
  c.outage = outages_.size();
  outages_.push_back(o);
  c.down = true;
  c.awaiting_ready = true;
  c.restart_at = Clock::now() +
                 std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(*delay));
  if (c.drives_motors) driver_died_s_ = o.died_s;
  if (c.drives_motors && spec_.time_mode() == LOCK_STEP && !paused_for_restart_ &&
      !time_driver_.empty()) {
    // The sim holds at the step it is on: it takes no step without its driver.
    SimControl pause;
    pause.set_command(SimControl::PAUSE);
    control_->publish(pause);
    paused_for_restart_ = true;
    std::cerr << "direx: restart: the sim holds (lock-step) until " << c.name << " is back"
              << std::endl;
  }
  return true;
}

void Run::Relaunch(Child& c) {
  {
    // The log goes on in the same file, after a line that says why.
    std::ofstream log(c.log, std::ios::app);
    log << "--- direx: restart " << c.budget->restarts() << " of " << c.name << " ---\n";
  }
  if (c.host.empty() && !spec_.network().disable_shm() && !c.shm_off) {
    // Fast DDS 2.9 (eProsima/Fast-DDS#4728): a new participant that takes
    // the killed one's shared-memory port removes it as a zombie and makes a
    // new one, while its peers go on writing into the removed segment: it
    // would never hear from them. Over UDP (loopback) it starts clean.
    c.args.insert(c.args.end(), {"--set", "network.disable_shm=true"});
    c.shm_off = true;
  }
  std::error_code ec;
  c.log_offset = static_cast<size_t>(fs::file_size(c.log, ec));
  c.key.clear();
  c.started = Clock::now();
  try {
    c.process = Launch(c.host, c.program, c.args, c.log);
  } catch (const std::exception& e) {
    std::cerr << "direx: error: cannot restart " << Where(c) << ": " << e.what() << std::endl;
    c.restart_at = Clock::now() + 1s;
    return;
  }
  c.down = false;
  Outage& o = outages_[c.outage];
  o.restarted_s = SinceLoop();
  o.new_pid = c.process->pid();
  std::cerr << "direx: restart: started " << Where(c) << " again (pid " << o.new_pid << ")"
            << std::endl;
}

// Lock-step: once every writer of `motors` is back and the sim has matched
// exactly the live ones (a dead writer's participant still owns the topic
// until its lease ends), the sim goes on.
void Run::ResumeIfWhole() {
  if (!paused_for_restart_) return;
  // Until the dead writer's participant lease has ended, the sim's reader may
  // still count it (and give it the topic): a command the new one sent for
  // the step the sim waits on would be dropped, and it answers each step once.
  const double lease_s = resolved_network(spec_.network()).participant_lease_s();
  if (SinceLoop() < driver_died_s_ + 1.5 * lease_s + 0.5) return;
  size_t drivers = 0;
  for (const Child& c : children_) {
    if (!c.drives_motors) continue;
    if (c.down || c.awaiting_ready) return;
    ++drivers;
  }
  std::map<std::string, Health> health = HealthByName();
  // The restarted driver has matched the sim (and every other peer) again...
  add_endpoints(bus_->local_endpoints(), health["launcher"]);
  if (!Unmatched(expected_, health).empty()) return;
  // ... and the dead one is gone.
  const auto sim = health.find(time_driver_);
  if (sim == health.end()) return;
  for (const EndpointMatch& e : sim->second.endpoints()) {
    if (e.topic() == "motors" && !e.writer() && e.matched() != drivers) return;
  }
  SimControl resume;
  resume.set_command(SimControl::RESUME);
  control_->publish(resume);
  paused_for_restart_ = false;
  std::cerr << "direx: restart: the sim goes on (every driver is back)" << std::endl;
}

nlohmann::json Run::OutagesJson() const {
  nlohmann::json list = nlohmann::json::array();
  for (const Outage& o : outages_) {
    list.push_back({{"service", o.name},
                    {"pid", o.pid},
                    {"exit", StatusText(o.status)},
                    {"restart", o.restart},
                    {"died_s", o.died_s},
                    {"died_sim_steps", o.died_steps},
                    {"backoff_s", o.delay_s},
                    {"restarted_s", o.restarted_s},
                    {"new_pid", o.new_pid},
                    {"ready_s", o.ready_s},
                    {"ready_sim_steps", o.ready_steps}});
  }
  return list;
}

// SIGTERM in reverse start order (the time driver first, the recorder last).
int Run::StopAll(const std::string& why) {
  std::cerr << "\ndirex: stopping (" << why << ")" << std::endl;
  int failures = 0;
  for (auto it = children_.rbegin(); it != children_.rend(); ++it) {
    if (it->down) {
      // Failed and waiting for its restart: its exit is in the log already.
      std::cerr << "direx: " << Where(*it) << " was down (restart " << it->budget->restarts()
                << " pending) at the stop" << std::endl;
      continue;
    }
    if (it->lost) {
      // Unreachable: its host stops it when the connection times out (remote.h).
      it->process->signal(SIGKILL);
      it->process->wait_exit(2s);
      continue;
    }
    // A remote service stops when ssh's stdin closes (remote.h).
    if (it->host.empty()) {
      it->process->signal(SIGTERM);
    } else {
      it->process->close_stdin();
    }
    auto code = it->process->wait_exit(10s);
    if (!code) {
      std::cerr << "direx: " << Where(*it) << " did not stop within 10 s; killing it" << std::endl;
      it->process->signal(SIGKILL);
      it->process->wait_exit(2s);
      ++failures;
    } else if (*code != 0 && *code != 128 + SIGTERM) {
      // (Ended by the SIGTERM itself: stopped before its program took signals.)
      std::cerr << "direx: " << Where(*it) << " exited with " << *code << "\n"
                << it->process->tail(10);
      ++failures;
    }
  }
  return failures;
}

// services.json (counters and wall time), then the monitor's report and
// behaviour summary of the recording.
void Run::WriteServices(double wall_s, const std::string& outcome) {
  AwaitFinalHeartbeat();
  nlohmann::json services = nlohmann::json::object();
  for (const auto& [name, h] : HealthByName()) {
    services[name] = std::map<std::string, uint64_t>(h.counters().begin(), h.counters().end());
  }
  std::ofstream(run_dir_ + "/services.json")
      << nlohmann::json{{"wall_s", wall_s},
                        {"outcome", outcome},
                        {"services", services},
                        {"sim_steps", SimSteps(in_process_, time_driver_)},
                        {"restarts", OutagesJson()}}
             .dump(2)
      << std::endl;
}

void Run::Summarise(double wall_s, const std::string& bin_dir) {
  AwaitFinalHeartbeat();
  nlohmann::json services = nlohmann::json::object();
  for (const auto& [name, h] : HealthByName()) {
    services[name] = std::map<std::string, uint64_t>(h.counters().begin(), h.counters().end());
    for (const auto& [key, value] : h.counters()) {
      const std::string base =
          key.substr(key.find('.') == std::string::npos ? 0 : key.find('.') + 1);
      for (const char* notable :
           {"lockstep_miss", "stale_ticks", "divergences", "bad_command_length"}) {
        if (base == notable && value > 0)
          std::cerr << "direx: note: " << name << " counted " << value << " " << key << std::endl;
      }
    }
  }
  std::ofstream(run_dir_ + "/services.json")
      << nlohmann::json{{"wall_s", wall_s},
                        {"outcome", outcome_},
                        {"services", services},
                        {"sim_steps", SimSteps(in_process_, time_driver_)},
                        {"restarts", OutagesJson()}}
             .dump(2)
      << std::endl;
  const std::string monitor = bin_dir + "/direx-monitor";
  if (!outages_.empty()) {
    std::map<std::string, int> per;
    for (const Outage& o : outages_) ++per[o.name];
    std::cerr << "direx: " << outages_.size() << " restart(s):";
    for (const auto& [name, n] : per) std::cerr << " " << name << " x" << n;
    std::cerr << std::endl;
  }
  if (!fs::exists(run_dir_ + "/recording.mcap") || !fs::exists(monitor)) return;
  Process report(monitor, {"report", run_dir_}, run_dir_ + "/logs/report.log");
  const auto rc = report.wait_exit(5min);
  if (!rc) {
    std::cerr << "direx: the report did not finish within 5 min (a busy machine?); the run is "
                 "complete, make the report with: direx-monitor report "
              << run_dir_ << "\n";
    return;
  }
  if (*rc != 0) {
    std::cerr << "direx: the report failed (exit " << *rc << "):\n" << report.tail(10);
    return;
  }
  try {
    std::ifstream in(run_dir_ + "/run_summary.json");
    const nlohmann::json summary = nlohmann::json::parse(in);
    for (const auto& r : summary["robots"]) std::cerr << "direx: " << r.dump() << std::endl;
    // What a restarted service cost: each gap of the recording set (monitor/gaps.h).
    if (summary.contains("recording")) {
      const auto& rec = summary["recording"];
      const auto segments = rec.find("segments");
      const auto gaps = rec.find("gaps");
      if (segments != rec.end() && gaps != rec.end()) {
        std::cerr << "direx: recording: " << segments->dump() << " segment(s), " << gaps->size()
                  << " gap(s)" << std::endl;
        for (const auto& g : *gaps) std::cerr << "direx: gap: " << g.dump() << std::endl;
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "direx: could not read run_summary.json: " << e.what() << std::endl;
  }
}

int Run::Execute(const std::vector<Planned>& plan, bool in_process, const std::string& bin_dir) {
  std::cerr << "direx: run " << fs::path(run_dir_).filename().string() << " in " << run_dir_
            << " (domain " << spec_.domain_id() << ", partition " << spec_.partition()
            << (in_process ? ", in one process" : "") << ")" << std::endl;
  const auto started = Clock::now();
  std::string time_driver;
  for (const Planned& p : plan) {
    if (p.placement.drives_time) time_driver = p.placement.name;
  }
  time_driver_ = time_driver;
  in_process_ = in_process;
  std::vector<Planned> processes = plan;
  if (in_process) {
    std::string error;
    processes = {NodeOf(plan, bin_dir, &error)};
    processes[0].placement.drives_time = true;
  }
  const std::string run_id = fs::path(run_dir_).filename().string();
  for (const std::string& name : used_hosts(spec_))
    hosts_[name] = remote_host(spec_, name, bin_dir, run_id);
  int code = PrepareHosts();
  if (code == 0) code = StartDiscoveryServer();
  if (code == 0) code = Start(processes, run_dir_ + "/spec.pbtxt");
  if (code == 0 && !in_process) code = Barrier(processes);
  if (code != 0) {
    // Stopped before the run began: the folder still says how it ended.
    BringBack();
    const double wall = std::chrono::duration<double>(Clock::now() - started).count();
    WriteServices(wall, code == 130 ? "interrupted during start-up" : "failed during start-up");
    return code;
  }
  std::cerr << "direx: " << children_.size() << (in_process ? " process" : " services") << " ready"
            << std::endl;
  const auto loop_started = Clock::now();
  code = Supervise(in_process, time_driver);
  if (!outages_.empty()) {
    // Each killed service left its shared-memory files behind (issue 15).
    const ShmCleanResult shm = clean_stale_shared_memory();
    if (shm.removed > 0)
      std::cerr << "direx: removed " << shm.removed
                << " shared-memory files of the services that were killed" << std::endl;
  }
  // The loop alone (start-up and shutdown aside): what benchmarks compare.
  const double dt = spec_.sim().control_dt() > 0 ? spec_.sim().control_dt() : 0.01;
  std::cerr << "direx: " << static_cast<double>(SimSteps(in_process, time_driver)) * dt
            << " s simulated in " << std::chrono::duration<double>(loop_end_ - loop_started).count()
            << " s" << std::endl;
  const double wall = std::chrono::duration<double>(Clock::now() - started).count();
  std::cerr << "direx: run took " << wall << " s" << std::endl;
  BringBack();
  Summarise(wall, bin_dir);
  std::cout << run_dir_ << std::endl;
  return code;
}

int RunCommand(const Options& o) {
  // From the first moment: a SIGTERM during start-up stops what has started
  // and leaves a consistent folder (or none), never half a run.
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);
  ExperimentSpec spec;
  try {
    spec = load_spec(o.spec_path, o.overrides);
  } catch (const SpecError& e) {
    std::cerr << "direx: error: " << e.what() << std::endl;
    return 2;
  }
  if (o.duration) {
    if (!std::isfinite(*o.duration) || *o.duration <= 0) {
      std::cerr << "direx: error: --duration " << *o.duration
                << ": must be a finite number of simulated seconds > 0" << std::endl;
      return 2;
    }
    spec.set_duration_s(*o.duration);
  }
  if (!o.ssh_identity.empty()) spec.mutable_ssh()->set_identity_file(o.ssh_identity);
  if (!o.ssh_known_hosts.empty()) spec.mutable_ssh()->set_known_hosts(o.ssh_known_hosts);
  // The files ssh needs, for the hosts this run uses (remote.h).
  const std::vector<std::string> used = used_hosts(spec);
  for (const HostSpec& h : spec.hosts()) {
    if (std::find(used.begin(), used.end(), h.name()) == used.end()) continue;
    const std::string identity =
        h.identity_file().empty() ? spec.ssh().identity_file() : h.identity_file();
    const std::string known = h.known_hosts().empty() ? spec.ssh().known_hosts() : h.known_hosts();
    for (const auto& [field, value] :
         {std::pair<std::string, std::string>{"identity_file", identity}, {"known_hosts", known}}) {
      if (!value.empty() && !fs::exists(value)) {
        std::cerr << "direx: error: host " << h.name() << ": " << field << " \"" << value
                  << "\": no such file (hosts[]." << field << ", ssh." << field << " or --ssh-"
                  << (field == "identity_file" ? "identity" : "known-hosts") << ")" << std::endl;
        return 2;
      }
    }
  }
  // Without a discovery server, the participants of a run across hosts find
  // each other through every address of the run as initial peers.
  *spec.mutable_network() = local_network(spec);
  // Names become paths (a run folder, logs, binaries next to the launcher): the
  // spec's ranges hold each to one path component (idl/experiment.proto).
  const std::string bin_dir = SelfDir();
  // Two runs started in the same second get different folders.
  std::string run_id = RunIdOf(spec);
  if (spec.run_dir().empty()) {
    const std::string base = run_id;
    for (int n = 2; fs::exists(o.runs_dir + "/" + run_id); ++n)
      run_id = base + "-" + std::to_string(n);
  }
  const std::string run_dir =
      fs::absolute(spec.run_dir().empty() ? o.runs_dir + "/" + run_id : spec.run_dir())
          .lexically_normal()
          .string();
  const bool own_partition = spec.partition().empty();
  if (own_partition) spec.set_partition(run_id);
  spec.set_run_dir(run_dir);  // services that write files (the recorder) write here

  // Wiring, from each service's table for this very spec, before any folder exists.
  std::vector<Planned> plan = PlanOf(spec, bin_dir);
  // DDS Security: each process is handed its identity; every file is checked now.
  if (spec.security().enabled()) {
    std::string bad = security::PrepareSecureRun(spec);
    for (Planned& p : plan) {
      if (!bad.empty()) break;
      const std::string id = security::IdentityOfProcess(spec, p.binary, p.args, &bad);
      if (!id.empty()) p.args.insert(p.args.end(), {"--set", "security.identity=" + id});
    }
    if (!bad.empty()) {
      std::cerr << "direx: error: " << bad << std::endl;
      return 2;
    }
  }
  char tmp[] = "/tmp/direx-spec-XXXXXX";
  const int fd = mkstemp(tmp);
  if (fd < 0) {
    std::cerr << "direx: error: cannot create a temporary file in /tmp" << std::endl;
    return 1;
  }
  close(fd);
  std::ofstream(tmp) << to_text(spec);
  std::string error = DescribeAll(plan, tmp);
  fs::remove(tmp);
  if (g_stop) {
    std::cerr << "direx: interrupted before the run started; nothing was created" << std::endl;
    return 130;
  }
  if (!error.empty()) {
    std::cerr << "direx: error: " << error << std::endl;
    return 2;
  }
  std::vector<Placement> placements{LauncherPlacement()};
  for (const Planned& p : plan) placements.push_back(p.placement);
  const std::vector<std::string> wiring = CheckWiring(placements);
  if (o.in_process) NodeOf(plan, bin_dir, &error);
  if (!wiring.empty() || !error.empty()) {
    for (const std::string& w : wiring) std::cerr << "direx: error: " << w << std::endl;
    if (!error.empty()) std::cerr << "direx: error: " << error << std::endl;
    return 2;
  }
  // Restart policies: the time driver is never restarted (restart.h).
  std::vector<std::string> restart_errors = check_restart(spec);
  bool restarts = spec.restart().mode() == RestartPolicy::ON_FAILURE;
  for (const Planned& p : plan) {
    restarts = restarts || p.restart.mode() == RestartPolicy::ON_FAILURE;
    if (p.placement.drives_time && p.restart.mode() == RestartPolicy::ON_FAILURE) {
      restart_errors.push_back("service '" + p.placement.name +
                               "': restart.mode = ON_FAILURE: the time driver is never restarted "
                               "(its state is the run's time)");
    }
  }
  if (!restart_errors.empty()) {
    for (const std::string& e : restart_errors) std::cerr << "direx: error: " << e << std::endl;
    return 2;
  }
  if (restarts && o.in_process) {
    std::cerr << "direx: note: --in-process: the restart policies do not apply (one process)"
              << std::endl;
  }
  if (o.check) return 0;

  // Leftovers of participants killed with SIGKILL (issue 15: 12-15 per domain).
  const ShmCleanResult shm = clean_stale_shared_memory();
  if (shm.removed > 0) {
    std::cerr << "direx: removed " << shm.removed
              << " stale shared-memory files of killed participants from /dev/shm" << std::endl;
  }
  Run run(spec, run_dir, o.quiet);
  if (!run.Connect()) return 1;
  // A run of its own partition (the default) cannot meet another; a named
  // partition can, and two runs there would record each other's data.
  if (!own_partition) {
    const std::string other = run.OtherRunOnThePartition(1500ms);
    if (!other.empty()) {
      std::cerr << "direx: error: " << other << std::endl;
      return 2;
    }
  }
  if (g_stop) return 130;
  try {
    fs::create_directories(run_dir + "/logs");
  } catch (const fs::filesystem_error& e) {
    std::cerr << "direx: error: cannot create the run folder " << run_dir << ": "
              << e.code().message() << " (see --runs-dir)" << std::endl;
    return 2;
  }
  std::ofstream spec_out(run_dir + "/spec.pbtxt");
  if (!(spec_out << to_text(spec)) || !spec_out.flush()) {
    std::cerr << "direx: error: cannot write " << run_dir << "/spec.pbtxt" << std::endl;
    return 2;
  }
  spec_out.close();
  return run.Execute(plan, o.in_process, bin_dir);
}

}  // namespace
}  // namespace direx::launch

int main(int argc, char** argv) {
  CLI::App app("direx: run experiments (services on this machine, one run folder each)", "direx");
  app.require_subcommand(0, 1);
  bool describe = false;
  app.add_flag("--describe", describe, "Print the launcher's topics as JSON and exit");
  direx::launch::Options o;
  double duration = 0;
  auto* run = app.add_subcommand(
      "run", "Run an experiment spec: wire, start its services, wait, stop, summarise");
  run->add_option("spec", o.spec_path,
                  "Experiment spec (protobuf text; default: the built-in defaults)")
      ->check(CLI::ExistingFile);
  run->add_option("--set", o.overrides, "Override a spec field: path=value (repeatable)");
  run->add_option("--runs-dir", o.runs_dir, "Where run folders go (default: runs)");
  auto* duration_option =
      run->add_option("--duration", duration, "Simulated seconds (overrides duration_s)");
  run->add_flag("--in-process", o.in_process,
                "Run every component in one process on the in-memory bus (direx-node): the same "
                "messages as the distributed run, without DDS");
  run->add_flag("--quiet", o.quiet, "No progress line");
  run->add_option("--ssh-identity", o.ssh_identity,
                  "Private key for the hosts of the spec (ssh -i; sets ssh.identity_file)");
  run->add_option("--ssh-known-hosts", o.ssh_known_hosts,
                  "known_hosts file with the hosts' keys (sets ssh.known_hosts)");
  run->add_flag("--check", o.check,
                "Check the spec and the wiring (as a run does), then exit: 0 or 2; runs nothing");
  direx::sweep::SweepCli sweep(app);
  direx::security::SecurityCli security(app);
  CLI11_PARSE(app, argc, argv);
  if (describe) {
    const auto self = direx::launch::LauncherPlacement();
    nlohmann::json topics = nlohmann::json::array();
    for (const auto& e : self.endpoints) {
      topics.push_back({{"topic", e.topic},
                        {"type", e.type},
                        {"direction", e.publishes ? "publish" : "subscribe"},
                        {"qos", e.qos}});
    }
    std::cout << nlohmann::json{{"service", "direx"}, {"topics", topics}}.dump(2) << std::endl;
    return 0;
  }
  if (*run) {
    if (duration_option->count() > 0) o.duration = duration;
    return direx::launch::RunCommand(o);
  }
  if (sweep.parsed()) return sweep.Run(direx::launch::SelfDir() + "/direx");
  if (security.parsed()) return security.Run();
  std::cout << app.help() << std::endl;
  return 0;
}
