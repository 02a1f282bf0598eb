// A sweep's design: the runs that `direx sweep SPEC` makes of a spec with a
// `sweep { ... }` block (idl/experiment.proto SweepSpec).
//
// The spec without its sweep block is the base run. A design gives points
// (one value per axis): GRID every combination, LIST the axes' values side by
// side, RANDOM `samples` points drawn with the design seed. Each point runs
// once per seed (`seeds`, or `repeats` seeds from the spec's seed on). A run
// is the base with `path=value` applied per axis exactly as `--set` applies
// it, and its seed; it is named by the hash of that resolved spec without the
// fields that only place it (run_dir, partition, domain_id), so a sweep run
// again finds the runs it already has, whatever their order or placement.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "direx/idl/experiment.pb.h"

namespace direx::sweep {

struct SweepRun {
  size_t index = 0;                 // position in the plan
  size_t point = 0;                 // design point: a row of summary.csv
  std::vector<std::string> values;  // one per axis, as given to --set
  uint64_t seed = 0;
  ExperimentSpec spec;  // base + values + seed; no sweep block
  std::string hash;     // RunHash(spec)
};

struct SweepPlan {
  std::vector<std::string> paths;  // the axes' paths, in spec order
  size_t points = 0;
  std::vector<SweepRun> runs;  // point-major: every seed of point 0, then point 1, ...
};

// Where the sweep block's fields are in a spec file, for error messages.
class SweepLocations {
 public:
  SweepLocations() = default;  // nothing known: errors name the field only
  // Parses `text` (the spec file `file`) once more only to find its fields.
  SweepLocations(const std::string& file, const std::string& text);

  // "file:line:column: sweep.FIELD" (or "sweep.axes[i].FIELD" with an axis),
  // without the location when the field is not in the file (a default, --set).
  std::string Name(const std::string& field, int axis = -1,
                   const std::string& axis_field = "") const;

 private:
  std::string file_;
  // (field, axis, axis_field) -> "line:column"
  std::vector<std::pair<std::string, std::string>> places_;
};

// Expands `spec.sweep()` on `spec`. Throws SpecError naming the field (with
// its file:line:column when `where` knows it): an axis without a path or
// values, a path that --set refuses or that is not the sweep's to set (seed,
// run_dir, partition, domain_id, sweep), a value the field does not take or
// that makes the run spec invalid, lists of unequal length, two points that
// resolve to the same run.
SweepPlan ExpandSweep(const ExperimentSpec& spec, const SweepLocations& where = {});

// 16 hex digits: FNV-1a 64 of the spec's text format without run_dir,
// partition, domain_id and sweep.
std::string RunHash(const ExperimentSpec& spec);

}  // namespace direx::sweep
