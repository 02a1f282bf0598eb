// The launcher's restart policy (ExperimentSpec.restart, ServiceLaunch.restart;
// docs/runtime.md, Supervision): a service that ends by itself before the run
// does is started again after a back-off, up to a number of restarts, or its
// exit ends the run. The time driver is never restarted: the run's time is its
// state.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "direx/idl/experiment.pb.h"

namespace direx::launch {

// A RestartPolicy with its defaults filled in.
struct RestartRule {
  bool on_failure = false;
  uint32_t max_restarts = 5;
  double backoff_s = 0.5;
  double backoff_max_s = 30;
  double stable_s = 10;
};

// The rule of a service: its own policy, else the run's, else NEVER.
RestartRule resolved_restart(const ExperimentSpec& spec, const RestartPolicy& own);

// Errors across fields, one sentence each naming the field: a back-off whose
// maximum is below its start.
std::vector<std::string> check_restart(const ExperimentSpec& spec);

// The restarts of one service: when its process fails, whether and after how
// long it starts again.
class RestartBudget {
 public:
  explicit RestartBudget(RestartRule rule) : rule_(rule) {}
  // A failure of a process that ran `ran_s` seconds: the delay before the
  // restart, or nothing when the policy is NEVER or the restarts are spent.
  // The delay is backoff_s, doubled for each failure that follows a restart
  // within stable_s, at most backoff_max_s.
  std::optional<double> next_delay(double ran_s);
  uint32_t restarts() const { return restarts_; }
  const RestartRule& rule() const { return rule_; }

 private:
  RestartRule rule_;
  uint32_t restarts_ = 0;
  uint32_t quick_failures_ = 0;  // failures in a row, each within stable_s of its start
};

}  // namespace direx::launch
