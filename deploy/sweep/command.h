// The launcher's sweep subcommands: `direx sweep SPEC` (runner.h) and the
// Slurm array task `direx sweep-task SWEEP_DIR HASH`.
#pragma once

#include <CLI/CLI.hpp>
#include <string>

#include "deploy/sweep/runner.h"

namespace direx::sweep {

class SweepCli {
 public:
  // Adds both subcommands to `app`.
  explicit SweepCli(CLI::App& app);
  // Whether one of them was given, and then its exit status.
  bool parsed() const;
  int Run(const std::string& direx);

 private:
  SweepOptions options_;
  double duration_ = 0;
  std::string task_dir_, task_hash_;
  CLI::App* sweep_ = nullptr;
  CLI::App* task_ = nullptr;
  CLI::Option* duration_option_ = nullptr;
};

}  // namespace direx::sweep
