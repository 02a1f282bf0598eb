#include "deploy/sweep/slurm.h"

#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "services/runtime/process.h"

namespace direx::sweep {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

// A shell single-quoted string.
std::string Quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

// Runs a Slurm client command to its end; its exit status, stdout and stderr.
struct Output {
  int code = -1;
  std::string out, err;
};
Output Call(const std::string& program, const std::vector<std::string>& args) {
  Process p(program, args);
  Output o;
  o.code = p.wait_exit(60s).value_or(-1);
  o.out = p.stdout_text();
  o.err = p.stderr_text();
  return o;
}

}  // namespace

std::string BatchScript(const std::string& sweep_dir, const std::string& direx,
                        const std::string& job_name, size_t tasks, int throttle,
                        const SlurmConfig& slurm) {
  std::ostringstream s;
  s << "#!/bin/sh\n"
    << "# direx sweep: one array task per run; written by `direx sweep --backend slurm`.\n"
    << "#SBATCH --job-name=" << job_name << "\n"
    << "#SBATCH --array=0-" << (tasks == 0 ? 0 : tasks - 1) << "%" << std::max(1, throttle) << "\n"
    << "#SBATCH --ntasks=1\n"
    << "#SBATCH --cpus-per-task=1\n"
    << "#SBATCH --output=" << sweep_dir << "/slurm/task-%a.out\n"
    << "#SBATCH --chdir=" << sweep_dir << "\n";
  if (!slurm.partition().empty()) s << "#SBATCH --partition=" << slurm.partition() << "\n";
  if (!slurm.time_limit().empty()) s << "#SBATCH --time=" << slurm.time_limit() << "\n";
  for (const std::string& arg : slurm.sbatch_args()) s << "#SBATCH " << arg << "\n";
  s << "hash=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" " << Quote(sweep_dir + "/slurm/tasks.txt")
    << ")\n"
    << "exec " << Quote(direx) << " sweep-task " << Quote(sweep_dir) << " \"$hash\"\n";
  return s.str();
}

std::string FindProgram(const std::string& name) {
  if (name.find('/') != std::string::npos) return access(name.c_str(), X_OK) == 0 ? name : "";
  const char* path = std::getenv("PATH");
  std::stringstream dirs(path == nullptr ? "/usr/bin:/bin" : path);
  std::string dir;
  while (std::getline(dirs, dir, ':')) {
    const std::string candidate = (dir.empty() ? "." : dir) + "/" + name;
    if (access(candidate.c_str(), X_OK) == 0) return candidate;
  }
  return "";
}

std::string RunOnSlurm(const SlurmRun& run, const std::atomic<bool>& stop,
                       const std::function<void()>& poll, std::string* job_id) {
  const std::string sbatch = FindProgram("sbatch"), squeue = FindProgram("squeue"),
                    scancel = FindProgram("scancel");
  if (sbatch.empty() || squeue.empty() || scancel.empty())
    return "the Slurm backend needs sbatch, squeue and scancel in PATH (Debian: slurm-client)";
  const fs::path dir = fs::path(run.sweep_dir) / "slurm";
  fs::create_directories(dir);
  {
    std::ofstream tasks(dir / "tasks.txt");
    for (const std::string& h : run.hashes) tasks << h << "\n";
    std::ofstream script(dir / "sweep.sbatch");
    script << BatchScript(run.sweep_dir, run.direx, run.job_name, run.hashes.size(), run.throttle,
                          run.slurm);
    if (!tasks.flush() || !script.flush()) return "cannot write " + dir.string();
  }
  const Output submitted = Call(sbatch, {"--parsable", (dir / "sweep.sbatch").string()});
  if (submitted.code != 0) {
    return "sbatch refused the job (exit " + std::to_string(submitted.code) +
           "): " + submitted.err + submitted.out;
  }
  // --parsable prints "id" or "id;cluster".
  *job_id = submitted.out.substr(0, submitted.out.find_first_of(";\n"));
  std::ofstream(dir / "job_id") << *job_id << "\n";
  bool cancelled = false;
  const auto cancel_deadline_after = 60s;
  auto cancel_deadline = std::chrono::steady_clock::now();
  while (true) {
    poll();
    if (stop && !cancelled) {
      Call(scancel, {*job_id});
      cancelled = true;
      cancel_deadline = std::chrono::steady_clock::now() + cancel_deadline_after;
    }
    // Every task of the array, pending or running; nothing once all ended
    // (or an error once Slurm has forgotten the job).
    const Output queue = Call(squeue, {"-h", "-r", "-j", *job_id, "-o", "%i"});
    if (queue.code != 0 || queue.out.find_first_not_of(" \n") == std::string::npos) break;
    if (cancelled && std::chrono::steady_clock::now() > cancel_deadline)
      return "job " + *job_id + " still queued 60 s after scancel";
    std::this_thread::sleep_for(1s);
  }
  poll();
  return "";
}

}  // namespace direx::sweep
