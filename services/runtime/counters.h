// Named event counters, shared by a service's threads and published in its
// health heartbeat (e.g. "bad_payload.motors", "lockstep_miss").
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>

namespace direx {

class Counters {
 public:
  // Returns the counter of that name, creating it at zero. The reference stays
  // valid for the lifetime of this object; incrementing it is lock-free.
  std::atomic<uint64_t>& operator[](const std::string& name) {
    std::lock_guard<std::mutex> lock(mutex_);
    auto& slot = counters_[name];
    if (!slot) slot = std::make_unique<std::atomic<uint64_t>>(0);
    return *slot;
  }

  // An error its component cannot go on from, such as an exception out of a
  // message callback on a bus thread: counted as "faults", the first one kept.
  // The component's service logs it and stops with exit 1 (component.cc).
  void report_fault(const std::string& what) {
    (*this)["faults"].fetch_add(1);
    std::lock_guard<std::mutex> lock(mutex_);
    if (fault_.empty()) fault_ = what.empty() ? "unknown fault" : what;
    faulted_.store(true);
  }
  bool faulted() const { return faulted_.load(); }
  std::string fault() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return fault_;
  }

  std::map<std::string, uint64_t> snapshot() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::map<std::string, uint64_t> out;
    for (const auto& [name, value] : counters_) out[name] = value->load(std::memory_order_relaxed);
    return out;
  }

 private:
  mutable std::mutex mutex_;
  std::map<std::string, std::unique_ptr<std::atomic<uint64_t>>> counters_;
  std::string fault_;
  std::atomic<bool> faulted_{false};
};

}  // namespace direx
