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

// One token bucket: refilled at `rate` per second up to `burst`, full at its
// first sample. Also the live view server's per-client decimation.
struct TokenBucket {
  double tokens = 0;
  std::chrono::steady_clock::time_point last;
  bool started = false;

  // Whether a sample at `now` may pass (and spends a token if so).
  bool take(double rate, double burst, std::chrono::steady_clock::time_point now) {
    tokens =
        started ? std::min(burst, tokens + rate * std::chrono::duration<double>(now - last).count())
                : burst;
    started = true;
    last = now;
    if (tokens < 1) return false;
    tokens -= 1;
    return true;
  }
};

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
    return buckets_[{writer, robot}].take(rate_, burst_, now);
  }

 private:
  const double rate_;
  const double burst_;
  std::mutex mutex_;
  std::map<std::pair<Guid, std::uint32_t>, TokenBucket> buckets_;
};

}  // namespace direx
