// The Slurm backend of a sweep: one job array, one array task per run still
// to do, submitted with sbatch, watched with squeue, cancelled with scancel.
// The cluster is whatever the Slurm client commands reach (SLURM_CONF); the
// sweep folder must be on a file system that the nodes share (on one host,
// it is).
#pragma once

#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "direx/idl/experiment.pb.h"

namespace direx::sweep {

// The batch script of an array over SWEEP_DIR/slurm/tasks.txt (one hash a
// line): task i runs `direx sweep-task SWEEP_DIR <line i+1>`, its output in
// SWEEP_DIR/slurm/task-<i>.out.
std::string BatchScript(const std::string& sweep_dir, const std::string& direx,
                        const std::string& job_name, size_t tasks, int throttle,
                        const SlurmConfig& slurm);

// A program's path from PATH; empty when it is not there.
std::string FindProgram(const std::string& name);

struct SlurmRun {
  std::string sweep_dir;
  std::string direx;
  std::string job_name;
  std::vector<std::string> hashes;  // the runs to do, in task order
  int throttle = 1;
  SlurmConfig slurm;
};

// Submits the array and waits until no task of it is left in the queue,
// calling `poll` about once a second; scancel on `stop`. Returns "" or what
// went wrong (sbatch refused the job, ...). `job_id` gets the array's id.
std::string RunOnSlurm(const SlurmRun& run, const std::atomic<bool>& stop,
                       const std::function<void()>& poll, std::string* job_id);

}  // namespace direx::sweep
