// direx: the local launcher. `direx run SPEC` starts the services an
// experiment spec names as child processes on this machine, checks their
// wiring, waits until each reports healthy, shows a progress line, stops
// everything cleanly at the end time or on Ctrl-C, and reports any child that
// dies with its exit status and last log lines. Each run gets its own DDS
// partition (the run id) and its own runs/<run-id>/ with the resolved spec,
// the logs, a timeline of what it observed, plots and a summary.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <condition_variable>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include "deploy/launcher/run_summary.h"
#include "direx/idl/controller.pb.h"
#include "direx/idl/health.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/sensor.pb.h"
#include "services/runtime/dds_bus.h"
#include "services/runtime/process.h"
#include "services/runtime/spec.h"
#include "services/runtime/topic.h"

namespace fs = std::filesystem;

namespace direx {
namespace {

using Clock = std::chrono::steady_clock;

std::atomic<bool> g_stop{false};

std::string self_dir() {
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return ec ? "." : self.parent_path().string();
}

std::string run_id_of(const ExperimentSpec& spec) {
  const std::time_t now = std::time(nullptr);
  std::tm utc{};
  gmtime_r(&now, &utc);
  std::ostringstream id;
  id << (spec.name().empty() ? "run" : spec.name()) << "-" << std::put_time(&utc, "%Y%m%d-%H%M%S")
     << "-s" << spec.seed();
  return id.str();
}

// The services of a run: the spec's list, or the default experiment's.
std::vector<ServiceLaunch> services_of(const ExperimentSpec& spec, const std::string& bin_dir) {
  std::vector<ServiceLaunch> services(spec.services().begin(), spec.services().end());
  if (!services.empty()) return services;
  // The recorder starts first and, as services stop in reverse order, stops
  // last, so that it records the whole run.
  if (fs::exists(bin_dir + "/direx-monitor")) {
    ServiceLaunch monitor;
    monitor.set_name("monitor");
    monitor.set_binary("direx-monitor");
    monitor.add_args("record");
    services.push_back(monitor);
  }
  ServiceLaunch sim;
  sim.set_name("sim");
  sim.set_binary("direx-sim");
  services.push_back(sim);
  ServiceLaunch controller;
  controller.set_name("controller");
  controller.set_binary("direx-controller");
  services.push_back(controller);
  return services;
}

struct Declared {
  std::string service;
  std::string topic;
  bool publishes;
};

// Runs `binary [its args] --describe` (args first: a subcommand such as
// `direx-monitor record` describes itself) and reads its topic table.
std::vector<Declared> describe(const std::string& path, const ServiceLaunch& launch, std::string* error) {
  const std::string& service = launch.name();
  std::vector<std::string> args(launch.args().begin(), launch.args().end());
  args.push_back("--describe");
  Process p(path, args);
  const auto code = p.wait_exit(std::chrono::seconds(20));
  if (!code || *code != 0) {
    *error = service + ": `" + path + " --describe` failed: " + p.describe();
    return {};
  }
  std::vector<Declared> out;
  try {
    const auto j = nlohmann::json::parse(p.stdout_text());
    for (const auto& t : j.at("topics")) {
      out.push_back({service, t.at("topic"), t.at("direction") == "publish"});
    }
  } catch (const std::exception& e) {
    *error = service + ": bad --describe output: " + e.what();
  }
  return out;
}

void on_signal(int) { g_stop = true; }

int run(const std::string& spec_path, const std::vector<std::string>& overrides, const std::string& runs_dir,
        double duration_override, bool quiet) {
  ExperimentSpec spec;
  try {
    spec = load_spec(spec_path, overrides);
  } catch (const SpecError& e) {
    std::cerr << "direx: error: " << e.what() << std::endl;
    return 2;
  }
  if (duration_override > 0) spec.set_duration_s(duration_override);
  const std::string bin_dir = self_dir();
  const std::string run_id = run_id_of(spec);
  const std::string run_dir =
      fs::absolute(spec.run_dir().empty() ? runs_dir + "/" + run_id : spec.run_dir()).lexically_normal().string();
  if (spec.partition().empty()) spec.set_partition(run_id);
  spec.set_run_dir(run_dir);  // services that write files (the recorder) write here
  fs::create_directories(run_dir + "/logs");
  const std::string spec_file = run_dir + "/spec.pbtxt";
  std::ofstream(spec_file) << to_text(spec);

  // Wiring: every subscribed topic should have a publisher among the services.
  const auto services = services_of(spec, bin_dir);
  std::vector<Declared> declared;
  for (const auto& s : services) {
    const std::string path = bin_dir + "/" + s.binary();
    if (!fs::exists(path)) {
      std::cerr << "direx: error: service '" << s.name() << "': no binary " << path << std::endl;
      return 2;
    }
    std::string error;
    auto table = describe(path, s, &error);
    if (!error.empty()) {
      std::cerr << "direx: error: " << error << std::endl;
      return 2;
    }
    declared.insert(declared.end(), table.begin(), table.end());
  }
  std::set<std::string> published;
  for (const auto& d : declared) {
    if (d.publishes) published.insert(d.topic);
  }
  for (const auto& d : declared) {
    if (!d.publishes && published.count(d.topic) == 0) {
      std::cerr << "direx: note: " << d.service << " subscribes to '" << d.topic
                << "', which no service of this run publishes" << std::endl;
    }
  }

  // The launcher's own participant, in the run's partition.
  DdsOptions options;
  options.domain_id = spec.domain_id();
  options.partition = spec.partition();
  options.network = spec.network();
  options.participant_name = "direx-launcher@" + std::to_string(getpid());
  std::unique_ptr<Bus> bus;
  try {
    bus = make_dds_bus(options);
  } catch (const std::exception& e) {
    std::cerr << "direx: error: " << e.what() << std::endl;
    return 1;
  }
  RunObserver observer;
  std::mutex health_mutex;
  std::map<int, Health> health_by_pid;
  Subscriber<Health> health(*bus, topic_of<Health>("health", Qos::kStream), [&](const Health& h, const SampleInfo&) {
    std::lock_guard<std::mutex> lock(health_mutex);
    health_by_pid[static_cast<int>(h.pid())] = h;
  });
  Subscriber<ControllerState> states(*bus, topic_of<ControllerState>("controller_state", Qos::kStream),
                                     [&](const ControllerState& s, const SampleInfo&) { observer.on_state(s); });
  Subscriber<MotorCommand> motors(*bus, topic_of<MotorCommand>("motors", Qos::kCommand, true),
                                  [&](const MotorCommand& m, const SampleInfo&) { observer.on_motors(m); });
  Subscriber<SensorSample> sensors(*bus, topic_of<SensorSample>("sensors", Qos::kStream),
                                   [&](const SensorSample& s, const SampleInfo&) { observer.on_sensors(s); });

  // Start the services, each with the resolved spec and its own log.
  struct Child {
    std::string name;
    std::unique_ptr<Process> process;
  };
  struct Launch {
    std::string name, path;
    std::vector<std::string> args;
    std::string log;
  };
  std::vector<Child> children;
  std::vector<Launch> launches;
  std::cerr << "direx: run " << run_id << " in " << run_dir << " (domain " << spec.domain_id() << ", partition "
            << spec.partition() << ")" << std::endl;
  for (const auto& s : services) {
    const uint32_t instances = std::max<uint32_t>(1, s.instances());
    for (uint32_t i = 0; i < instances; ++i) {
      // The service's own arguments first: they may name a subcommand.
      std::vector<std::string> args(s.args().begin(), s.args().end());
      args.insert(args.end(), {"--spec", spec_file});
      std::vector<uint32_t> robots(s.robots().begin(), s.robots().end());
      if (instances > 1) {
        // Split the robots between the instances, round robin.
        if (robots.empty()) {
          for (const auto& r : spec.robots()) robots.push_back(r.id());
        }
        std::vector<uint32_t> mine;
        for (size_t k = i; k < robots.size(); k += instances) mine.push_back(robots[k]);
        robots = mine;
      }
      if (!robots.empty()) {
        std::string list;
        for (uint32_t r : robots) list += (list.empty() ? "" : ",") + std::to_string(r);
        args.insert(args.end(), {"--robots", list});
      }
      const std::string name = instances > 1 ? s.name() + "-" + std::to_string(i) : s.name();
      const std::string log = run_dir + "/logs/" + name + ".log";
      launches.push_back({name, bin_dir + "/" + s.binary(), args, log});
    }
  }

  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  auto stop_all = [&](const std::string& why) {
    std::cerr << "\ndirex: stopping (" << why << ")" << std::endl;
    for (auto it = children.rbegin(); it != children.rend(); ++it) it->process->signal(SIGTERM);
    int failures = 0;
    for (auto& c : children) {
      auto code = c.process->wait_exit(std::chrono::seconds(5));
      if (!code) {
        std::cerr << "direx: " << c.name << " did not stop within 5 s; killing it" << std::endl;
        c.process->signal(SIGKILL);
        code = c.process->wait_exit(std::chrono::seconds(2));
        ++failures;
      } else if (*code != 0) {
        std::cerr << "direx: " << c.name << " exited with " << *code << "\n" << c.process->tail(10);
        ++failures;
      }
    }
    return failures;
  };
  auto dead_child = [&]() -> const Child* {
    for (const auto& c : children) {
      if (!c.process->running()) return &c;
    }
    return nullptr;
  };

  // Services start in the order listed, each once the previous one reports
  // READY: the recorder and the controller are listening before the sim takes
  // its first step.
  auto is_ready = [&](const Child& c) {
    std::lock_guard<std::mutex> lock(health_mutex);
    auto h = health_by_pid.find(c.process->pid());
    return h != health_by_pid.end() && h->second.state() == Health::READY;
  };
  for (const auto& launch : launches) {
    children.push_back({launch.name, std::make_unique<Process>(launch.path, launch.args, launch.log)});
    const Child& child = children.back();
    const auto ready_deadline = Clock::now() + std::chrono::seconds(30);
    while (!is_ready(child)) {
      if (g_stop) return stop_all("interrupted") > 0 ? 1 : 130;
      if (!child.process->running()) {
        std::cerr << "direx: error: " << child.name << " exited during start-up with "
                  << child.process->wait_exit(std::chrono::seconds(1)).value_or(-1) << "; last lines of its log:\n"
                  << child.process->tail(15);
        stop_all("a service failed");
        return 1;
      }
      if (Clock::now() > ready_deadline) {
        std::cerr << "direx: error: " << child.name << " did not report READY within 30 s; last lines of its log:\n"
                  << child.process->tail(15);
        stop_all("start-up timeout");
        return 1;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  }
  std::cerr << "direx: " << children.size() << " services ready" << std::endl;

  // Run until the simulated end time.
  const auto started = Clock::now();
  auto last_print = Clock::now() - std::chrono::seconds(10);
  auto last_progress = Clock::now();
  double last_sim_time = 0;
  double printed_sim_time = 0;
  const bool tty = isatty(STDERR_FILENO) != 0;
  int code = 0;
  std::string why = "end time reached";
  while (true) {
    const double t = observer.sim_time();
    if (t > last_sim_time) {
      last_sim_time = t;
      last_progress = Clock::now();
    }
    if (!quiet && Clock::now() - last_print > std::chrono::milliseconds(tty ? 500 : 5000)) {
      // Real-time factor over the last interval, not since the start.
      const double interval = std::chrono::duration<double>(Clock::now() - last_print).count();
      const double rtf = interval < 60 ? (t - printed_sim_time) / interval : 0;
      last_print = Clock::now();
      printed_sim_time = t;
      std::ostringstream line;
      line << std::fixed << std::setprecision(1) << "t=" << t << "/" << spec.duration_s() << " s  rtf="
           << rtf << "x";
      for (const auto& [robot, latest] : observer.latest()) {
        line << std::setprecision(4) << "  robot " << robot << ": TLE(10 s)=" << latest.first
             << std::setprecision(2) << " speed=" << latest.second << " m/s";
      }
      std::cerr << (tty ? "\r" : "") << line.str() << (tty ? "   " : "\n") << std::flush;
    }
    if (spec.duration_s() > 0 && t >= spec.duration_s()) break;
    if (g_stop) {
      why = "interrupted";
      code = 130;
      break;
    }
    if (const Child* c = dead_child()) {
      // A service that ends by itself with success (the sim at its end time)
      // ends the run; any other exit is a failure.
      const int status = c->process->wait_exit(std::chrono::seconds(1)).value_or(-1);
      if (status == 0) {
        why = c->name + " finished";
        break;
      }
      std::cerr << "\ndirex: error: " << c->name << " died with exit status " << status
                << "; last lines of its log:\n"
                << c->process->tail(15);
      why = c->name + " died";
      code = 1;
      break;
    }
    if (Clock::now() - last_progress > std::chrono::seconds(30)) {
      std::cerr << "\ndirex: error: simulated time stuck at " << t << " s for 30 s" << std::endl;
      why = "no progress";
      code = 1;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  const int failures = stop_all(why);
  if (code == 0 && failures > 0) code = 1;
  const double wall = std::chrono::duration<double>(Clock::now() - started).count();
  std::cerr << "direx: " << last_sim_time << " s simulated in " << wall << " s" << std::endl;
  // The monitor's report (plots of TLE, motors, trajectory) first; the
  // launcher's behaviour summary is appended to it.
  if (fs::exists(run_dir + "/recording.mcap") && fs::exists(bin_dir + "/direx-monitor")) {
    Process report(bin_dir + "/direx-monitor", {"report", run_dir}, run_dir + "/logs/report.log");
    const auto rc = report.wait_exit(std::chrono::minutes(5));
    if (!rc || *rc != 0) std::cerr << "direx: the report failed:\n" << report.tail(10);
  }
  try {
    const double dt = spec.sim().control_dt() > 0 ? spec.sim().control_dt() : 0.01;
    nlohmann::json counters = nlohmann::json::object();
    {
      std::lock_guard<std::mutex> lock(health_mutex);
      for (const auto& c : children) {
        const auto h = health_by_pid.find(c.process->pid());
        if (h == health_by_pid.end()) continue;
        counters[c.name] = nlohmann::json(std::map<std::string, uint64_t>(h->second.counters().begin(),
                                                                         h->second.counters().end()));
      }
    }
    for (const auto& [name, values] : counters.items()) {
      for (const auto& key : {"lockstep_miss", "stale_ticks", "divergences", "bad_command_length"}) {
        if (values.contains(key) && values[key].get<uint64_t>() > 0) {
          std::cerr << "direx: note: " << name << " counted " << values[key] << " " << key << std::endl;
        }
      }
    }
    // The recording holds every message; the launcher's own view may have
    // joined late (discovery) or dropped samples under load.
    const std::string recording = run_dir + "/recording.mcap";
    RunObserver recorded;
    const bool from_recording = fs::exists(recording) && observe_recording(recording, recorded) > 0;
    const nlohmann::json summary = summarize_run(
        run_dir, spec, (from_recording ? recorded : observer).trajectories(dt), wall, counters);
    for (const auto& r : summary["robots"]) std::cerr << "direx: " << r.dump() << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "direx: could not summarize the run: " << e.what() << std::endl;
  }
  std::cout << run_dir << std::endl;
  return code;
}

}  // namespace
}  // namespace direx

int main(int argc, char** argv) {
  CLI::App app("direx: run experiments (services on this machine, one run folder each)", "direx");
  app.require_subcommand(0, 1);
  bool describe = false;
  app.add_flag("--describe", describe, "Print the launcher's topics as JSON and exit");
  std::string spec_path = "";
  std::vector<std::string> overrides;
  std::string runs_dir = "runs";
  double duration = 0;
  bool quiet = false;
  auto* run = app.add_subcommand("run", "Run an experiment spec: start its services, wait, stop, summarize");
  run->add_option("spec", spec_path, "Experiment spec (protobuf text; default: the built-in defaults)")
      ->check(CLI::ExistingFile);
  run->add_option("--set", overrides, "Override a spec field: path=value (repeatable)");
  run->add_option("--runs-dir", runs_dir, "Where run folders go (default: runs)");
  run->add_option("--duration", duration, "Simulated seconds (overrides duration_s)");
  run->add_flag("--quiet", quiet, "No progress line");
  CLI11_PARSE(app, argc, argv);
  if (describe) {
    const nlohmann::json topics = nlohmann::json::array(
        {{{"topic", "health"}, {"type", "direx.Health"}, {"direction", "subscribe"}, {"qos", "stream"}},
         {{"topic", "sensors"}, {"type", "direx.SensorSample"}, {"direction", "subscribe"}, {"qos", "stream"}},
         {{"topic", "controller_state"}, {"type", "direx.ControllerState"}, {"direction", "subscribe"}, {"qos", "stream"}},
         {{"topic", "motors"}, {"type", "direx.MotorCommand"}, {"direction", "subscribe"}, {"qos", "command"}}});
    std::cout << nlohmann::json{{"service", "direx"}, {"topics", topics}}.dump(2) << std::endl;
    return 0;
  }
  if (*run) return direx::run(spec_path, overrides, runs_dir, duration, quiet);
  std::cout << app.help() << std::endl;
  return 0;
}
