// The launcher's restart policy: defaults, inheritance, back-off and budget.
#include "deploy/launcher/restart.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "services/runtime/spec.h"

namespace direx::launch {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

TEST(RestartTest, NeverByDefault) {
  ExperimentSpec spec;
  RestartBudget budget(resolved_restart(spec, RestartPolicy()));
  EXPECT_FALSE(budget.rule().on_failure);
  EXPECT_FALSE(budget.next_delay(100).has_value());
}

TEST(RestartTest, AServiceInheritsTheRunsPolicyUnlessItHasItsOwn) {
  ExperimentSpec spec;
  spec.mutable_restart()->set_mode(RestartPolicy::ON_FAILURE);
  spec.mutable_restart()->set_max_restarts(7);
  const RestartRule inherited = resolved_restart(spec, RestartPolicy());
  EXPECT_TRUE(inherited.on_failure);
  EXPECT_EQ(inherited.max_restarts, 7u);
  EXPECT_DOUBLE_EQ(inherited.backoff_s, 0.5);
  EXPECT_DOUBLE_EQ(inherited.backoff_max_s, 30);
  RestartPolicy never;
  never.set_mode(RestartPolicy::NEVER);
  EXPECT_FALSE(resolved_restart(spec, never).on_failure);
}

TEST(RestartTest, BackOffDoublesForQuickFailuresAndResetsAfterAStableRun) {
  RestartRule rule;
  rule.on_failure = true;
  rule.max_restarts = 100;
  rule.backoff_s = 0.5;
  rule.backoff_max_s = 3;
  rule.stable_s = 10;
  RestartBudget budget(rule);
  std::vector<double> delays;
  for (int i = 0; i < 5; ++i) delays.push_back(*budget.next_delay(1));
  EXPECT_THAT(delays, ElementsAre(0.5, 1, 2, 3, 3));
  EXPECT_DOUBLE_EQ(*budget.next_delay(10), 0.5);  // it had run stable_s
  EXPECT_DOUBLE_EQ(*budget.next_delay(0.1), 1);
  EXPECT_EQ(budget.restarts(), 7u);
}

TEST(RestartTest, TheBudgetEndsTheRestarts) {
  RestartRule rule;
  rule.on_failure = true;
  rule.max_restarts = 2;
  RestartBudget budget(rule);
  EXPECT_TRUE(budget.next_delay(60).has_value());
  EXPECT_TRUE(budget.next_delay(60).has_value());
  EXPECT_FALSE(budget.next_delay(60).has_value());
  EXPECT_EQ(budget.restarts(), 2u);
}

TEST(RestartTest, TheSpecRangesAndTheCrossFieldCheckNameTheField) {
  // Ranges come from the proto's annotations (spec_check.h).
  try {
    load_spec("", {"restart.backoff_s=-1"});
    ADD_FAILURE() << "a negative back-off was accepted";
  } catch (const SpecError& e) {
    EXPECT_THAT(e.what(), HasSubstr("restart.backoff_s = -1"));
  }
  try {
    load_spec("", {"restart.mode=SOMETIMES"});
    ADD_FAILURE() << "an unknown mode was accepted";
  } catch (const SpecError& e) {
    EXPECT_THAT(e.what(), HasSubstr("restart.mode"));
  }
  ExperimentSpec spec = load_spec("", {"restart.backoff_s=5", "restart.backoff_max_s=1"});
  EXPECT_THAT(check_restart(spec),
              ElementsAre(HasSubstr("restart.backoff_max_s = 1: must be >= restart.backoff_s")));
  EXPECT_THAT(check_restart(load_spec("", {"restart.mode=ON_FAILURE"})), IsEmpty());
}

}  // namespace
}  // namespace direx::launch
