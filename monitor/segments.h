// The recording of a run folder is a set of segments, one per start of the
// recorder: recording.mcap, then recording-1.mcap, recording-2.mcap, ... A
// recorder that the launcher restarts (docs/runtime.md, Supervision) writes
// the next segment and leaves the earlier ones as they are (a killed one's
// file is truncated: readers scan it up to its last complete record). Each
// segment has its own metrics, summary and rejected-sample files.
#pragma once

#include <string>
#include <vector>

namespace direx::monitor {

struct SegmentFiles {
  int index = 0;          // 0 for recording.mcap
  std::string recording;  // RUN_DIR/recording.mcap or RUN_DIR/recording-N.mcap
  std::string metrics;    // metrics.csv, metrics-N.csv
  std::string summary;    // summary.json, summary-N.json
  std::string rejected;   // rejected_samples.jsonl, rejected_samples-N.jsonl
};

// The files of segment `index` of `run_dir`.
SegmentFiles segment_files(const std::string& run_dir, int index);

// The first segment whose recording does not exist yet: what a recorder
// starting in `run_dir` writes.
SegmentFiles next_segment_files(const std::string& run_dir);

// The recordings of `run_dir` that exist, in segment order (empty if none).
std::vector<std::string> recording_segments(const std::string& run_dir);

}  // namespace direx::monitor
