#include "deploy/sweep/command.h"

namespace direx::sweep {

SweepCli::SweepCli(CLI::App& app) {
  sweep_ = app.add_subcommand(
      "sweep",
      "Run a parameter sweep: the spec's sweep block (grid, list or random design x seeds), one "
      "run folder per run, resumable; results.csv, summary.csv and plots in the sweep folder");
  sweep_->add_option("spec", options_.spec_path, "Experiment spec with a sweep { ... } block")
      ->required()
      ->check(CLI::ExistingFile);
  sweep_->add_option("--set", options_.overrides,
                     "Override a field of the base spec (or of the sweep block): path=value");
  duration_option_ =
      sweep_->add_option("--duration", duration_, "Simulated seconds of every run (duration_s)");
  sweep_->add_option("--runs-dir", options_.runs_dir,
                     "Where the sweep folder goes: RUNS_DIR/<name> (default: runs)");
  sweep_->add_option("--out", options_.out_dir, "The sweep folder itself (instead of --runs-dir)");
  sweep_
      ->add_option("--jobs,-j", options_.jobs,
                   "Runs at once (default: sweep.parallel, else 1); Slurm: the array's %N "
                   "unless sweep.slurm.throttle")
      ->check(CLI::Range(1, 256));
  sweep_->add_option("--backend", options_.backend, "local (a process pool here) or slurm")
      ->check(CLI::IsMember({"local", "slurm"}));
  sweep_->add_flag("--distributed", options_.distributed,
                   "Each run's services as processes over DDS (default: one process, in memory)");
  sweep_->add_flag("--retry-failed", options_.retry_failed, "Run failed runs again");
  sweep_->add_flag("--quiet", options_.quiet, "No progress line");

  task_ = app.add_subcommand("sweep-task", "One run of a sweep (what a Slurm array task runs)");
  task_->add_option("sweep_dir", task_dir_, "The sweep folder")->required();
  task_->add_option("hash", task_hash_, "The run (its hash, SWEEP_DIR/specs/HASH.pbtxt)")
      ->required();
}

bool SweepCli::parsed() const { return sweep_->parsed() || task_->parsed(); }

int SweepCli::Run(const std::string& direx) {
  if (task_->parsed()) return SweepTaskCommand(task_dir_, task_hash_, direx);
  options_.direx = direx;
  if (duration_option_->count() > 0) options_.duration = duration_;
  return SweepCommand(options_);
}

}  // namespace direx::sweep
