// The primitives section of a run's report (docs/primitives.md): for each robot with a
// trained model (model_<robot>.pb), the behaviours the trainer found (descriptor table),
// and how each primitive replayed in the player's tour (episode 2 + k plays primitive k):
// its descriptor over the episode after a settling time, beside the target, and whether
// it reproduces it; plus homeokinesis' own speed in the exploration episode.
// Writes RUN_DIR/primitives.json, RUN_DIR/plots/primitives_r<robot>.png and appends a
// "Primitives" section to RUN_DIR/report.md. `direx-monitor report` runs it.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace direx::monitor {

struct PrimitivesReportOptions {
  // The start of each tour episode left out of its descriptor (at most a sixth of it).
  double settle_s = 10.0;
  std::string gnuplot = "gnuplot";
};

// Returns the JSON written (empty if the run has no model). Throws std::runtime_error
// naming the file that is missing or unreadable.
nlohmann::json summarize_primitives(const std::string& run_dir,
                                    const PrimitivesReportOptions& options = {});

}  // namespace direx::monitor
