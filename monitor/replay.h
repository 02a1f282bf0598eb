// Replay: republishes a recording's messages on a Bus, at the original timing
// (scaled by a rate) or as fast as possible, so that a recorded run can drive
// the monitor or a trainer offline. Works on truncated recordings (up to the
// last complete record).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "services/runtime/bus.h"

namespace direx::monitor {

struct ReplayOptions {
  double rate = 1.0;  // 2 = twice as fast as recorded
  bool as_fast_as_possible = false;
  std::vector<std::string> topics;  // empty = every topic not excluded
  // Heartbeats of services that are not running would mislead tools.
  std::vector<std::string> exclude = {"health"};
  // Before publishing on a topic, wait up to this long for `min_readers`.
  std::size_t min_readers = 0;
  double wait_for_readers_s = 5;
  // At the end, wait up to this long for reliable readers to acknowledge.
  double wait_for_acknowledgments_s = 5;
};

struct ReplayStats {
  std::uint64_t published = 0;
  std::uint64_t failed = 0;   // refused by the bus
  std::uint64_t skipped = 0;  // excluded topics
  double wall_s = 0;          // time spent replaying
  double recorded_s = 0;      // span of the replayed log times
  bool truncated = false;     // the recording ended without summary and footer
  std::string stop_reason;
};

// Throws std::runtime_error naming the file when it cannot be read, and
// std::invalid_argument for a rate <= 0. `should_stop`, if given, is polled
// before every message.
ReplayStats Replay(Bus& bus, const std::string& recording_path, const ReplayOptions& options,
                   const std::function<bool()>& should_stop = {});

// The robot_id of a serialized per-robot message (field 1, uint32), or 0.
std::uint32_t RobotIdOf(std::string_view payload);

}  // namespace direx::monitor
