// Running a sweep: `direx sweep SPEC` expands the spec's sweep block
// (design.h), skips the runs it already has, runs the others on a backend,
// and gathers every run into SWEEP_DIR/results.csv, summary.csv, plots/ and
// report.md (results.h, plots.h).
//
// SWEEP_DIR (default runs/<spec name>) holds sweep.pbtxt (the resolved sweep
// spec), specs/<hash>.pbtxt (each run's spec) and runs/<hash>/, an ordinary
// run folder of `direx run` plus launcher.log and sweep_status.json (ok or
// failed, exit status, log tail). A run whose folder has an ok status is
// finished and is never run again; a folder without a status (a sweep that was
// killed) is run again from scratch; a failed run is kept as failed unless
// --retry-failed. Each run is its own `direx run` process, in one process
// (--in-process) unless the sweep is distributed, in the sweep's DDS domain
// and a partition of its own (sweep-<hash>), so parallel runs never match
// each other's endpoints.
//
// Backends: `local`, a pool of --jobs runs at once on this host; `slurm`, one
// job array with one task per run still to do, at most `throttle` at once
// (--array=0-N%throttle), each task `direx sweep-task SWEEP_DIR HASH`.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "deploy/sweep/design.h"
#include "deploy/sweep/results.h"

namespace direx::sweep {

struct SweepOptions {
  std::string spec_path;
  std::vector<std::string> overrides;  // --set, on the base spec
  std::optional<double> duration;      // --duration
  std::string runs_dir = "runs";
  std::string out_dir;            // empty = runs_dir/<name>
  int jobs = 0;                   // 0 = sweep.parallel, else 1
  std::string backend = "local";  // local | slurm
  bool distributed = false;       // or sweep.distributed
  bool retry_failed = false;
  bool quiet = false;
  std::string direx;  // this launcher's path
};

// Exit status: 0 every run finished, 1 a run failed (or the backend did),
// 2 bad input (before any folder exists), 130 interrupted.
int SweepCommand(const SweepOptions& options);

// One run of a sweep, as a Slurm array task runs it: SWEEP_DIR/specs/HASH.pbtxt
// into SWEEP_DIR/runs/HASH/ with its sweep_status.json. Exit status: the run's.
int SweepTaskCommand(const std::string& sweep_dir, const std::string& hash,
                     const std::string& direx);

// The recorded outcome of run `hash` (pending when its folder has no status).
RunResult LoadResult(const std::string& sweep_dir, const std::string& hash);

// "1h02m", "3m20s", "45s".
std::string FormatDuration(double seconds);

}  // namespace direx::sweep
