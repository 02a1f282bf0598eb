#include "monitor/segments.h"

#include <filesystem>

namespace direx::monitor {

namespace fs = std::filesystem;

SegmentFiles segment_files(const std::string& run_dir, int index) {
  const std::string suffix = index == 0 ? "" : "-" + std::to_string(index);
  const fs::path dir(run_dir);
  SegmentFiles f;
  f.index = index;
  f.recording = (dir / ("recording" + suffix + ".mcap")).string();
  f.metrics = (dir / ("metrics" + suffix + ".csv")).string();
  f.summary = (dir / ("summary" + suffix + ".json")).string();
  f.rejected = (dir / ("rejected_samples" + suffix + ".jsonl")).string();
  return f;
}

SegmentFiles next_segment_files(const std::string& run_dir) {
  int index = 0;
  while (fs::exists(segment_files(run_dir, index).recording)) ++index;
  return segment_files(run_dir, index);
}

std::vector<std::string> recording_segments(const std::string& run_dir) {
  // Segments are numbered without holes; a missing one ends the set.
  std::vector<std::string> out;
  for (int index = 0;; ++index) {
    const std::string path = segment_files(run_dir, index).recording;
    if (!fs::exists(path)) break;
    out.push_back(path);
  }
  return out;
}

}  // namespace direx::monitor
