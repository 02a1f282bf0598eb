#include "deploy/sweep/runner.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <mutex>
#include <sstream>
#include <thread>

#include "deploy/sweep/plots.h"
#include "deploy/sweep/slurm.h"
#include "services/runtime/process.h"
#include "services/runtime/spec.h"

namespace direx::sweep {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

constexpr int kTailLines = 20;

// A field of a JSON object, or `fallback` when it is missing or of another
// kind (json::value() trips GCC's -Wnull-dereference).
template <class T>
T Field(const nlohmann::json& j, const char* key, T fallback) {
  const auto it = j.find(key);
  if (it == j.end()) return fallback;
  try {
    return it->template get<T>();
  } catch (const nlohmann::json::exception&) {
    return fallback;
  }
}
constexpr int kDefaultResamples = 2000;

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// Written next to the file and renamed over it: a reader sees the old file or
// the whole new one, never half of it.
bool WriteAtomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!(out << text) || !out.flush()) return false;
  }
  std::error_code ec;
  fs::rename(tmp, path, ec);
  return !ec;
}

std::string LastLines(const std::string& text, int lines) {
  size_t at = text.size();
  if (at > 0 && text[at - 1] == '\n') --at;
  for (int n = 0; n < lines && at != std::string::npos && at > 0; ++n)
    at = text.rfind('\n', at - 1);
  return at == std::string::npos || at == 0 ? text : text.substr(at + 1);
}

std::string Describe(const SweepPlan& plan, const SweepRun& run) {
  std::string text;
  for (size_t a = 0; a < plan.paths.size(); ++a) text += plan.paths[a] + "=" + run.values[a] + ", ";
  return text + "seed " + std::to_string(run.seed);
}

// Runs one spec of the sweep with `direx run` and records its outcome in
// its folder. Pending (nothing recorded) when `stop` ended it.
RunResult RunOne(const fs::path& sweep_dir, const std::string& hash, bool distributed,
                 const std::string& direx, const std::atomic<bool>& stop) {
  const fs::path run_dir = sweep_dir / "runs" / hash;
  // Whatever an earlier, unfinished attempt left.
  fs::remove_all(run_dir);
  fs::create_directories(run_dir);
  std::vector<std::string> args{"run", (sweep_dir / "specs" / (hash + ".pbtxt")).string(),
                                "--quiet"};
  if (!distributed) args.push_back("--in-process");
  const auto started = Clock::now();
  Process p(direx, args, (run_dir / "launcher.log").string());
  bool stopping = false;
  std::optional<int> code;
  while (!(code = p.wait_exit(100ms))) {
    if (stop && !stopping) {
      p.signal(SIGTERM);
      stopping = true;
    }
  }
  RunResult r;
  if (stopping) return r;
  r.wall_s = std::chrono::duration<double>(Clock::now() - started).count();
  r.exit_code = *code;
  nlohmann::json status = {{"hash", hash}, {"exit_code", *code}, {"wall_s", r.wall_s}};
  if (*code == 0 && fs::exists(run_dir / "run_summary.json")) {
    r.status = RunResult::Status::kOk;
    status["status"] = "ok";
  } else {
    r.status = RunResult::Status::kFailed;
    r.log_tail = p.tail(kTailLines);
    if (*code == 0) r.log_tail += "\n(exit 0 but no run_summary.json)";
    status["status"] = "failed";
    status["log_tail"] = r.log_tail;
  }
  WriteAtomically(run_dir / "sweep_status.json", status.dump(2) + "\n");
  return LoadResult(sweep_dir.string(), hash);
}

// The header and progress line of a sweep.
class Progress {
 public:
  Progress(size_t total, size_t earlier, bool quiet)
      : total_(total), earlier_(earlier), quiet_(quiet), tty_(isatty(STDERR_FILENO) != 0) {}

  void Finished(bool ok, size_t running) {
    std::lock_guard<std::mutex> lock(mutex_);
    running_ = running;
    ++done_;
    failed_ += ok ? 0 : 1;
    Print(!tty_);
  }
  void Tick(size_t running) {
    std::lock_guard<std::mutex> lock(mutex_);
    running_ = running;
    if (tty_ && Clock::now() - last_ > 500ms) Print(true);
  }
  void End() {
    std::lock_guard<std::mutex> lock(mutex_);
    if (tty_ && !quiet_) std::cerr << "\n";
  }
  size_t done() const { return done_; }

 private:
  void Print(bool force) {
    if (quiet_ || !force) return;
    last_ = Clock::now();
    const double elapsed = std::chrono::duration<double>(last_ - start_).count();
    const size_t todo = total_ - earlier_;
    std::ostringstream line;
    line << "sweep: " << earlier_ + done_ << "/" << total_ << " runs";
    if (earlier_ > 0) line << " (" << earlier_ << " earlier)";
    line << ", " << failed_ << " failed, " << running_ << " running, " << FormatDuration(elapsed);
    if (done_ > 0 && done_ < todo) {
      line << ", ETA "
           << FormatDuration(elapsed / static_cast<double>(done_) *
                             static_cast<double>(todo - done_));
    }
    std::cerr << (tty_ ? "\r" : "") << line.str() << (tty_ ? "   " : "\n") << std::flush;
  }

  const size_t total_, earlier_;
  const bool quiet_, tty_;
  const Clock::time_point start_ = Clock::now();
  Clock::time_point last_ = Clock::now() - 10s;
  std::mutex mutex_;
  size_t done_ = 0, failed_ = 0, running_ = 0;
};

// Holds an exclusive lock on SWEEP_DIR/sweep.lock while it lives.
class DirLock {
 public:
  explicit DirLock(const fs::path& path) {
    fd_ = open(path.c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0644);
    locked_ = fd_ >= 0 && flock(fd_, LOCK_EX | LOCK_NB) == 0;
  }
  ~DirLock() {
    if (fd_ >= 0) close(fd_);
  }
  DirLock(const DirLock&) = delete;
  DirLock& operator=(const DirLock&) = delete;
  bool locked() const { return locked_; }

 private:
  int fd_ = -1;
  bool locked_ = false;
};

// Gathers every run's outcome into the sweep's files. Returns "" or what failed.
std::string Gather(const fs::path& dir, const ExperimentSpec& spec, const SweepPlan& plan,
                   std::vector<RunResult>& results) {
  for (size_t i = 0; i < plan.runs.size(); ++i)
    results[i] = LoadResult(dir.string(), plan.runs[i].hash);
  const SweepSpec& sweep = spec.sweep();
  const uint64_t seed = sweep.design_seed() != 0 ? sweep.design_seed() : spec.seed();
  const int resamples = sweep.bootstrap_resamples() > 0
                            ? static_cast<int>(sweep.bootstrap_resamples())
                            : kDefaultResamples;
  try {
    WriteResultsCsv((dir / "results.csv").string(), plan, results);
    const std::vector<CellSummary> cells = Summarise(plan, results, resamples, seed);
    WriteSummaryCsv((dir / "summary.csv").string(), plan, PointValues(plan), cells);
    PlotOptions plot;
    plot.metrics.assign(sweep.metrics().begin(), sweep.metrics().end());
    plot.resamples = resamples;
    plot.seed = seed;
    WritePlots(dir.string(), spec, plan, results, cells, plot);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

// What the launcher says of one spec with --check: "" or its errors.
std::string LauncherCheck(const ExperimentSpec& spec, bool distributed, const std::string& direx) {
  char path[] = "/tmp/direx-sweep-check-XXXXXX";
  const int fd = mkstemp(path);
  if (fd < 0) return "cannot create a temporary file in /tmp";
  close(fd);
  std::ofstream(path) << to_text(spec);
  std::vector<std::string> args{"run", path, "--check"};
  if (!distributed) args.push_back("--in-process");
  Process check(direx, args);
  const std::optional<int> code = check.wait_exit(120s);
  fs::remove(path);
  if (code && *code == 0) return "";
  std::string errors;
  std::stringstream lines(check.stderr_text());
  for (std::string line; std::getline(lines, line);) {
    if (line.rfind("direx: error: ", 0) == 0) line = line.substr(14);
    if (!line.empty()) errors += (errors.empty() ? "" : "\n  ") + line;
  }
  return errors.empty() ? "`direx run --check` exited with " + std::to_string(code.value_or(-1))
                        : errors;
}

// The launcher's own checks (every service's --describe validates its part
// of the spec; the wiring) of the base run and of each axis value on it
// (for a range, its two ends), `jobs` at once. Throws SpecError naming the
// axis value that a run would refuse.
void CheckValues(const ExperimentSpec& spec, const SweepLocations& where, bool distributed,
                 int jobs, const std::string& direx) {
  struct Check {
    ExperimentSpec spec;
    std::string name, assignment, error;
  };
  ExperimentSpec base = spec;
  base.clear_sweep();
  std::vector<Check> checks{{base, where.Name(""), "", ""}};
  for (int a = 0; a < spec.sweep().axes_size(); ++a) {
    const SweepSpec::Axis& axis = spec.sweep().axes(a);
    std::vector<std::pair<std::string, std::string>> values;  // (field, value)
    for (int v = 0; v < axis.values_size(); ++v) {
      values.emplace_back("values[" + std::to_string(v) + "]", axis.values(v));
    }
    if (axis.values_size() == 0) {
      auto end = [&](double x) {
        char text[32];
        std::snprintf(text, sizeof text, axis.integer() ? "%.0f" : "%.6g", x);
        return std::string(text);
      };
      values.emplace_back("min", end(axis.min()));
      values.emplace_back("max", end(axis.max()));
    }
    for (const auto& [field, value] : values) {
      Check c{base, where.Name("axes", a, field), axis.path() + "=" + value, ""};
      apply_override(c.assignment, c.spec);  // ExpandSweep applied it already
      checks.push_back(std::move(c));
    }
  }
  std::atomic<size_t> next{0};
  std::vector<std::thread> workers;
  for (int w = 0; w < std::max(1, jobs); ++w) {
    workers.emplace_back([&] {
      for (size_t k = next++; k < checks.size(); k = next++) {
        checks[k].error = LauncherCheck(checks[k].spec, distributed, direx);
      }
    });
  }
  for (auto& w : workers) w.join();
  for (const Check& c : checks) {
    if (c.error.empty()) continue;
    throw SpecError(c.name + ": " +
                    (c.assignment.empty() ? "the base run is refused:\n  "
                                          : "a run with " + c.assignment + " is refused:\n  ") +
                    c.error);
  }
}

bool PlainName(const std::string& name) {
  return !name.empty() && name.find('/') == std::string::npos && name != "." && name != "..";
}

}  // namespace

std::string FormatDuration(double seconds) {
  const auto s = static_cast<long long>(std::llround(std::max(0.0, seconds)));
  char text[32];
  if (s >= 3600) {
    std::snprintf(text, sizeof text, "%lldh%02lldm", s / 3600, s % 3600 / 60);
  } else if (s >= 60) {
    std::snprintf(text, sizeof text, "%lldm%02llds", s / 60, s % 60);
  } else {
    std::snprintf(text, sizeof text, "%llds", s);
  }
  return text;
}

RunResult LoadResult(const std::string& sweep_dir, const std::string& hash) {
  const fs::path run_dir = fs::path(sweep_dir) / "runs" / hash;
  RunResult r;
  nlohmann::json status;
  try {
    status = nlohmann::json::parse(ReadText(run_dir / "sweep_status.json"));
  } catch (const std::exception&) {
    return r;  // no status yet: pending
  }
  r.exit_code = Field(status, "exit_code", -1);
  r.wall_s = Field(status, "wall_s", 0.0);
  if (Field<std::string>(status, "status", "") != "ok") {
    r.status = RunResult::Status::kFailed;
    r.log_tail = Field<std::string>(status, "log_tail", "");
    return r;
  }
  try {
    r.numbers = FlattenSummary(nlohmann::json::parse(ReadText(run_dir / "run_summary.json")));
    r.status = RunResult::Status::kOk;
  } catch (const std::exception&) {
    // An ok status without a readable summary: run it again.
  }
  return r;
}

int SweepTaskCommand(const std::string& sweep_dir, const std::string& hash,
                     const std::string& direx) {
  const fs::path dir = fs::absolute(sweep_dir);
  if (hash.empty() || !PlainName(hash) || !fs::exists(dir / "specs" / (hash + ".pbtxt"))) {
    std::cerr << "direx sweep-task: error: no run '" << hash << "' in " << dir << "/specs"
              << std::endl;
    return 2;
  }
  bool distributed = false;
  try {
    distributed = Field(nlohmann::json::parse(ReadText(dir / "sweep.json")), "distributed", false);
  } catch (const std::exception& e) {
    std::cerr << "direx sweep-task: error: " << dir << "/sweep.json: " << e.what() << std::endl;
    return 2;
  }
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);
  const RunResult r = RunOne(dir, hash, distributed, direx, g_stop);
  if (r.status == RunResult::Status::kPending) return 130;
  std::cerr << "direx sweep-task: run " << hash << " " << to_string(r.status) << " (exit "
            << r.exit_code << ", " << r.wall_s << " s)" << std::endl;
  if (r.status == RunResult::Status::kFailed) std::cerr << r.log_tail << std::endl;
  return r.status == RunResult::Status::kOk ? 0 : 1;
}

int SweepCommand(const SweepOptions& o) {
  // Everything that can be wrong with the input, before any folder exists.
  ExperimentSpec spec;
  SweepPlan plan;
  try {
    spec = load_spec(o.spec_path, o.overrides);
    if (o.duration) {
      if (!std::isfinite(*o.duration) || *o.duration <= 0)
        throw SpecError("--duration: must be a finite number of simulated seconds > 0");
      spec.set_duration_s(*o.duration);
    }
    if (!PlainName(spec.name()))
      throw SpecError("name \"" + spec.name() +
                      "\": a sweep's name is one path component (it names its folder)");
    SweepLocations where;
    if (!o.spec_path.empty()) where = SweepLocations(o.spec_path, ReadText(o.spec_path));
    plan = ExpandSweep(spec, where);
    CheckValues(spec, where, o.distributed || spec.sweep().distributed(),
                o.jobs > 0 ? o.jobs : std::max<int>(1, static_cast<int>(spec.sweep().parallel())),
                o.direx);
  } catch (const SpecError& e) {
    std::cerr << "direx: error: " << e.what() << std::endl;
    return 2;
  }
  const SweepSpec& sweep = spec.sweep();
  const int jobs = o.jobs > 0 ? o.jobs : std::max<int>(1, static_cast<int>(sweep.parallel()));
  const bool distributed = o.distributed || sweep.distributed();
  if (o.backend != "local" && o.backend != "slurm") {
    std::cerr << "direx: error: --backend " << o.backend << ": local or slurm" << std::endl;
    return 2;
  }
  if (o.backend == "slurm" && FindProgram("sbatch").empty()) {
    std::cerr << "direx: error: --backend slurm: no sbatch in PATH (Debian: slurm-client)"
              << std::endl;
    return 2;
  }
  const fs::path dir =
      fs::absolute(o.out_dir.empty() ? fs::path(o.runs_dir) / spec.name() : fs::path(o.out_dir))
          .lexically_normal();

  // The sweep's folder, its spec and one spec per run.
  try {
    fs::create_directories(dir / "specs");
    fs::create_directories(dir / "runs");
  } catch (const fs::filesystem_error& e) {
    std::cerr << "direx: error: cannot create the sweep folder " << dir << ": "
              << e.code().message() << std::endl;
    return 2;
  }
  DirLock lock(dir / "sweep.lock");
  if (!lock.locked()) {
    std::cerr << "direx: error: another sweep is running in " << dir << std::endl;
    return 1;
  }
  bool written = WriteAtomically(dir / "sweep.pbtxt", to_text(spec)) &&
                 WriteAtomically(dir / "sweep.json", nlohmann::json{{"name", spec.name()},
                                                                    {"distributed", distributed},
                                                                    {"runs", plan.runs.size()},
                                                                    {"points", plan.points}}
                                                             .dump(2) +
                                                         "\n");
  for (SweepRun& run : plan.runs) {
    run.spec.set_run_dir((dir / "runs" / run.hash).string());
    run.spec.set_partition("sweep-" + run.hash);
    const fs::path file = dir / "specs" / (run.hash + ".pbtxt");
    written = written && WriteAtomically(file, to_text(run.spec));
  }
  if (!written) {
    std::cerr << "direx: error: cannot write the specs in " << dir << std::endl;
    return 1;
  }

  // What is left to do.
  std::vector<RunResult> results(plan.runs.size());
  std::vector<size_t> todo;
  size_t failed_earlier = 0;
  for (size_t i = 0; i < plan.runs.size(); ++i) {
    results[i] = LoadResult(dir.string(), plan.runs[i].hash);
    if (results[i].status == RunResult::Status::kFailed && !o.retry_failed) ++failed_earlier;
    if (results[i].status == RunResult::Status::kPending ||
        (results[i].status == RunResult::Status::kFailed && o.retry_failed)) {
      todo.push_back(i);
    }
  }
  const size_t earlier = plan.runs.size() - todo.size();
  std::cerr << "direx: sweep " << spec.name() << ": " << plan.runs.size() << " runs ("
            << plan.points << " points x " << plan.runs.size() / std::max<size_t>(1, plan.points)
            << " seeds), " << earlier << " done earlier"
            << (failed_earlier > 0 ? " (" + std::to_string(failed_earlier) +
                                         " of them failed; --retry-failed runs them again)"
                                   : "")
            << ", " << todo.size() << " to run " << (o.backend == "slurm" ? "on Slurm" : "here")
            << ", "
            << (o.backend == "slurm" && sweep.slurm().throttle() > 0
                    ? static_cast<int>(sweep.slurm().throttle())
                    : jobs)
            << " at once, " << (distributed ? "distributed" : "in one process each") << ", in "
            << dir.string() << std::endl;

  g_stop = false;
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);
  Progress progress(plan.runs.size(), earlier, o.quiet);
  std::string backend_error;
  if (o.backend == "local") {
    std::atomic<size_t> next{0}, running{0};
    std::mutex mutex;
    std::vector<std::thread> workers;
    // Each worker starts its runs from its own thread, which outlives them
    // (a child's parent-death signal follows the thread that started it).
    for (int w = 0; w < jobs; ++w) {
      workers.emplace_back([&] {
        while (!g_stop) {
          const size_t k = next++;
          if (k >= todo.size()) break;
          ++running;
          const RunResult r = RunOne(dir, plan.runs[todo[k]].hash, distributed, o.direx, g_stop);
          const size_t still = --running;
          if (r.status == RunResult::Status::kPending) continue;
          {
            std::lock_guard<std::mutex> guard(mutex);
            results[todo[k]] = r;
          }
          progress.Finished(r.status == RunResult::Status::kOk, still);
        }
      });
    }
    while (progress.done() < todo.size() && !(g_stop && running == 0)) {
      progress.Tick(running);
      std::this_thread::sleep_for(100ms);
    }
    for (auto& w : workers) w.join();
  } else {
    SlurmRun run;
    run.sweep_dir = dir.string();
    run.direx = o.direx;
    run.job_name = "direx-" + spec.name();
    for (size_t i : todo) run.hashes.push_back(plan.runs[i].hash);
    run.throttle = sweep.slurm().throttle() > 0 ? static_cast<int>(sweep.slurm().throttle()) : jobs;
    run.slurm = sweep.slurm();
    std::vector<bool> seen(todo.size(), false);
    auto poll = [&] {
      std::vector<size_t> ended;
      size_t running = 0;
      for (size_t k = 0; k < todo.size(); ++k) {
        if (seen[k]) continue;
        const std::string& hash = plan.runs[todo[k]].hash;
        const RunResult r = LoadResult(dir.string(), hash);
        if (r.status != RunResult::Status::kPending) {
          seen[k] = true;
          ended.push_back(k);
        } else if (fs::exists(dir / "runs" / hash)) {
          ++running;  // a task has started it
        }
      }
      for (size_t k : ended) {
        progress.Finished(
            LoadResult(dir.string(), plan.runs[todo[k]].hash).status == RunResult::Status::kOk,
            running);
      }
      progress.Tick(running);
    };
    std::string job_id;
    if (!todo.empty()) backend_error = RunOnSlurm(run, g_stop, poll, &job_id);
    // A task that ended without a status (killed by Slurm: time limit,
    // node failure) is a failed run with the task's output.
    for (size_t k = 0; k < todo.size() && backend_error.empty() && !g_stop; ++k) {
      const std::string& hash = plan.runs[todo[k]].hash;
      if (LoadResult(dir.string(), hash).status != RunResult::Status::kPending) continue;
      const fs::path out = dir / "slurm" / ("task-" + std::to_string(k) + ".out");
      fs::create_directories(dir / "runs" / hash);
      WriteAtomically(
          dir / "runs" / hash / "sweep_status.json",
          nlohmann::json{{"hash", hash},
                         {"status", "failed"},
                         {"exit_code", -1},
                         {"slurm_job", job_id},
                         {"log_tail", "the Slurm task ended without a status; " + out.string() +
                                          ":\n" + LastLines(ReadText(out), kTailLines)}}
                  .dump(2) +
              "\n");
      progress.Finished(false, 0);
    }
  }
  progress.End();

  const std::string gather_error = Gather(dir, spec, plan, results);
  size_t ok = 0, failed = 0;
  for (size_t i = 0; i < plan.runs.size(); ++i) {
    if (results[i].status == RunResult::Status::kOk) ++ok;
    if (results[i].status != RunResult::Status::kFailed) continue;
    ++failed;
    std::cerr << "direx: sweep: run " << plan.runs[i].hash << " (" << Describe(plan, plan.runs[i])
              << ") failed with exit status " << results[i].exit_code << "; last lines of "
              << (dir / "runs" / plan.runs[i].hash / "launcher.log").string() << ":\n"
              << LastLines(results[i].log_tail, 8) << std::endl;
  }
  std::cerr << "direx: sweep " << spec.name() << ": " << ok << " of " << plan.runs.size()
            << " runs finished, " << failed << " failed" << (g_stop ? ", interrupted" : "") << "; "
            << (dir / "results.csv").string() << std::endl;
  if (!backend_error.empty()) std::cerr << "direx: error: " << backend_error << std::endl;
  if (!gather_error.empty()) std::cerr << "direx: error: " << gather_error << std::endl;
  std::cout << dir.string() << std::endl;
  if (g_stop) return 130;
  return failed > 0 || !backend_error.empty() || !gather_error.empty() || ok < plan.runs.size() ? 1
                                                                                                : 0;
}

}  // namespace direx::sweep
