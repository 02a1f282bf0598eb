#include "deploy/launcher/restart.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace direx::launch {

RestartRule resolved_restart(const ExperimentSpec& spec, const RestartPolicy& own) {
  const RestartPolicy& p = own.mode() != RestartPolicy::DEFAULT ? own : spec.restart();
  RestartRule rule;
  rule.on_failure = p.mode() == RestartPolicy::ON_FAILURE;
  if (p.max_restarts() > 0) rule.max_restarts = p.max_restarts();
  if (p.backoff_s() > 0) rule.backoff_s = p.backoff_s();
  if (p.backoff_max_s() > 0) rule.backoff_max_s = p.backoff_max_s();
  if (p.stable_s() > 0) rule.stable_s = p.stable_s();
  return rule;
}

std::vector<std::string> check_restart(const ExperimentSpec& spec) {
  std::vector<std::string> errors;
  auto check = [&](const std::string& where, const RestartPolicy& p) {
    if (p.backoff_s() > 0 && p.backoff_max_s() > 0 && p.backoff_max_s() < p.backoff_s()) {
      std::ostringstream e;
      e << where << ".backoff_max_s = " << p.backoff_max_s() << ": must be >= " << where
        << ".backoff_s (" << p.backoff_s() << ")";
      errors.push_back(e.str());
    }
  };
  check("restart", spec.restart());
  for (int i = 0; i < spec.services_size(); ++i)
    check("services[" + std::to_string(i) + "].restart", spec.services(i).restart());
  return errors;
}

std::optional<double> RestartBudget::next_delay(double ran_s) {
  if (!rule_.on_failure || restarts_ >= rule_.max_restarts) return std::nullopt;
  if (ran_s >= rule_.stable_s) quick_failures_ = 0;
  const double delay = std::min(
      rule_.backoff_max_s,
      rule_.backoff_s * std::pow(2.0, static_cast<double>(std::min(quick_failures_, 60u))));
  ++quick_failures_;
  ++restarts_;
  return delay;
}

}  // namespace direx::launch
