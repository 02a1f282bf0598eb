// The closed loop as `direx run --in-process` builds it: the sim and the
// controller components from one resolved spec on the in-memory bus, in
// direx-node's start order. The negative controls of specs/homeokinesis.md
// §1.7 (check 2) on the one run path: a loop with nothing to learn and no
// noise, and the zero controller of deploy/experiments/controls/zero.pbtxt,
// leave the passive sphere at rest.
#include <gtest/gtest.h>
#include <spdlog/sinks/null_sink.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "direx/idl/sensor.pb.h"
#include "services/controller/controller_component.h"
#include "services/runtime/component.h"
#include "services/runtime/memory_bus.h"
#include "services/runtime/spec.h"
#include "services/runtime/topic.h"
#include "sim_server/runner.h"

namespace direx {
namespace {

struct Travel {
  uint64_t samples = 0;
  double path_length = 0;   // Σ |Δp_xy|, m
  double net_distance = 0;  // |p_end − p_start|_xy, m
  double min_up_z = 1;      // z of the body's z axis
};

// Runs the spec's sim and controller to the spec's end time and follows the
// sphere's shell centre on `sensors`.
Travel RunInProcess(const std::string& spec_file, const std::vector<std::string>& overrides) {
  const ExperimentSpec spec = load_spec(std::string(DIREX_SOURCE_DIR) + "/" + spec_file, overrides);
  auto log =
      std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
  std::unique_ptr<Bus> bus = make_memory_bus();
  Travel travel;
  double x0 = 0, y0 = 0, x = 0, y = 0;
  Subscriber<SensorSample> sensors(*bus, topic_in(sim::SimKind().topics(spec), "sensors"),
                                   [&](const SensorSample& s, const SampleInfo&) {
                                     const double px = s.task().position().x(),
                                                  py = s.task().position().y();
                                     if (travel.samples == 0) {
                                       x0 = x = px;
                                       y0 = y = py;
                                     }
                                     travel.path_length += std::hypot(px - x, py - y);
                                     x = px;
                                     y = py;
                                     travel.min_up_z = std::min(travel.min_up_z, s.task().up().z());
                                     ++travel.samples;
                                   });
  Counters controller_counters, sim_counters;
  ComponentContext controller_context{*bus, spec, {}, controller_counters, *log};
  std::unique_ptr<Component> controller = controller::ControllerKind().make(controller_context);
  ComponentContext sim_context{*bus, spec, {}, sim_counters, *log};
  std::unique_ptr<Component> sim = sim::SimKind().make(sim_context);
  sim->run([] { return false; });
  EXPECT_EQ(sim_counters["lockstep_miss"].load(), 0u);
  travel.net_distance = std::hypot(x - x0, y - y0);
  return travel;
}

// C = I with nothing learnt and no noise: y = tanh(x) of an upright sphere at
// rest is 0, so nothing may move.
TEST(InProcessLoopTest, NegativeControlLeavesTheSphereAtRest) {
  const Travel t = RunInProcess(
      "deploy/experiments/sphere_homeokinesis.pbtxt",
      {"duration_s=20", "controller.form=SOX", "controller.eps_c=0", "controller.noise.kind=NONE"});
  EXPECT_EQ(t.samples, 2000u);
  EXPECT_LT(t.net_distance, 0.01);
  EXPECT_LT(t.path_length, 0.05);
  EXPECT_GT(t.min_up_z, 0.999);
}

// The zero controller with the learning run's sensor noise: motors exactly 0.
TEST(InProcessLoopTest, ZeroControlLeavesTheSphereAtRest) {
  const Travel t =
      RunInProcess("deploy/experiments/controls/zero.pbtxt", {"duration_s=20", "seed=3"});
  EXPECT_EQ(t.samples, 2000u);
  EXPECT_LT(t.net_distance, 0.01);
  EXPECT_LT(t.path_length, 0.05);
  EXPECT_GT(t.min_up_z, 0.999);
}

// The learning run itself moves the sphere: the two tests above can fail.
TEST(InProcessLoopTest, TheLearningRunMovesTheSphere) {
  const Travel t = RunInProcess("deploy/experiments/sphere_homeokinesis.pbtxt", {"duration_s=20"});
  EXPECT_EQ(t.samples, 2000u);
  EXPECT_GT(t.path_length, 0.5);
}

}  // namespace
}  // namespace direx
