// Decimation of a stream by time (ReaderOptions::max_rate_hz, bus.h): a token
// bucket per writer and robot, refilled at the rate, holding a second's worth
// (at least one), so a stream at or below the rate passes whole even with
// jitter, and a faster one passes at the rate. Shared by the DDS bus's
// content filter (evaluated by the writer, or by the reader for writers that
// do not filter) and the in-memory bus.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <map>
#include <mutex>
#include <utility>

#include "services/runtime/bus.h"

namespace direx {

class RateGate {
 public:
  using Clock = std::chrono::steady_clock;

  // `max_rate_hz` > 0 and finite; anything else passes every sample.
  explicit RateGate(double max_rate_hz)
      : rate_(max_rate_hz > 0 && std::isfinite(max_rate_hz) ? max_rate_hz : 0),
        burst_(std::max(1.0, rate_)) {}

  // Whether the sample of `writer` for `robot` at `now` passes (and spends a token).
  bool pass(const Guid& writer, std::uint32_t robot, Clock::time_point now = Clock::now()) {
    if (rate_ == 0) return true;
    std::lock_guard<std::mutex> lock(mutex_);
    auto [it, first] = buckets_.try_emplace({writer, robot}, Bucket{burst_, now});
    Bucket& b = it->second;
    if (!first) {
      b.tokens =
          std::min(burst_, b.tokens + rate_ * std::chrono::duration<double>(now - b.last).count());
      b.last = now;
    }
    if (b.tokens < 1) return false;
    b.tokens -= 1;
    return true;
  }

 private:
  struct Bucket {
    double tokens;
    Clock::time_point last;
  };
  const double rate_;
  const double burst_;
  std::mutex mutex_;
  std::map<std::pair<Guid, std::uint32_t>, Bucket> buckets_;
};

}  // namespace direx
