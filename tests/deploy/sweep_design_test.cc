// A sweep's design: grid, list and random points x seeds, each run the base
// spec with --set applied, named by the hash of its resolved spec; bad sweep
// blocks are SpecErrors that name file:line:column and the field.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <set>

#include "deploy/sweep/design.h"
#include "services/runtime/spec.h"

namespace direx::sweep {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

ExperimentSpec Spec(const std::string& text) {
  ExperimentSpec spec = default_spec();
  merge_spec_text(text, "s.pbtxt", spec);
  if (spec.robots().empty()) spec.add_robots()->set_kind(SPHERE);
  return spec;
}

// The error of expanding `text`, with locations from the same text.
std::string ErrorOf(const std::string& text) {
  try {
    ExpandSweep(Spec(text), SweepLocations("s.pbtxt", text));
  } catch (const SpecError& e) {
    return e.what();
  }
  return "";
}

TEST(SweepDesign, GridIsEveryCombinationLastAxisFastestTimesSeeds) {
  const SweepPlan plan = ExpandSweep(Spec(R"(
    seed: 5
    sweep {
      axes { path: "controller.eps_c" values: "0.1" values: "0.2" }
      axes { path: "controller.noise.strength" values: "0" values: "0.05" values: "0.1" }
      repeats: 2
    })"));
  EXPECT_THAT(plan.paths, ElementsAre("controller.eps_c", "controller.noise.strength"));
  EXPECT_EQ(plan.points, 6u);
  ASSERT_EQ(plan.runs.size(), 12u);
  EXPECT_THAT(plan.runs[0].values, ElementsAre("0.1", "0"));
  EXPECT_EQ(plan.runs[0].seed, 5u);
  EXPECT_EQ(plan.runs[1].seed, 6u);
  EXPECT_EQ(plan.runs[1].point, 0u);
  EXPECT_THAT(plan.runs[2].values, ElementsAre("0.1", "0.05"));
  EXPECT_THAT(plan.runs[11].values, ElementsAre("0.2", "0.1"));
  EXPECT_EQ(plan.runs[11].point, 5u);
  // Each run is the base with the values set exactly as --set sets them.
  EXPECT_DOUBLE_EQ(plan.runs[11].spec.controller().eps_c(), 0.2);
  EXPECT_DOUBLE_EQ(plan.runs[11].spec.controller().noise().strength(), 0.1);
  EXPECT_EQ(plan.runs[11].spec.seed(), 6u);
  EXPECT_FALSE(plan.runs[11].spec.has_sweep());
  std::set<std::string> hashes;
  for (const auto& r : plan.runs) hashes.insert(r.hash);
  EXPECT_EQ(hashes.size(), 12u);
}

TEST(SweepDesign, ExplicitSeedsAndNoAxesGiveOnePoint) {
  const SweepPlan plan = ExpandSweep(Spec("sweep { seeds: 3 seeds: 9 }"));
  EXPECT_EQ(plan.points, 1u);
  ASSERT_EQ(plan.runs.size(), 2u);
  EXPECT_EQ(plan.runs[0].seed, 3u);
  EXPECT_EQ(plan.runs[1].seed, 9u);
}

TEST(SweepDesign, ListTakesValueIOfEveryAxis) {
  const SweepPlan plan = ExpandSweep(Spec(R"(
    sweep {
      design: LIST
      axes { path: "controller.eps_c" values: "0.1" values: "0.2" values: "0.3" }
      axes { path: "robots[0].kind" values: "SPHERE" values: "HEXAPOD" values: "SPHERE" }
    })"));
  ASSERT_EQ(plan.runs.size(), 3u);
  EXPECT_THAT(plan.runs[1].values, ElementsAre("0.2", "HEXAPOD"));
  EXPECT_EQ(plan.runs[1].spec.robots(0).kind(), HEXAPOD);
}

TEST(SweepDesign, RandomDrawsInItsRangeAndRepeatsForItsSeed) {
  const std::string text = R"(
    sweep {
      design: RANDOM samples: 50 design_seed: 7
      axes { path: "controller.eps_c" min: 0.001 max: 1 log_scale: true }
      axes { path: "sim.control_dt" values: "0.01" values: "0.005" }
      axes { path: "controller.matrix_decimation" min: 1 max: 10 integer: true }
    })";
  const SweepPlan a = ExpandSweep(Spec(text)), b = ExpandSweep(Spec(text));
  ASSERT_EQ(a.runs.size(), 50u);
  std::set<std::string> dts;
  bool low = false, high = false;
  for (size_t i = 0; i < a.runs.size(); ++i) {
    EXPECT_EQ(a.runs[i].values, b.runs[i].values);
    const double eps = a.runs[i].spec.controller().eps_c();
    EXPECT_GE(eps, 0.001);
    EXPECT_LE(eps, 1);
    low = low || eps < 0.01;  // log scale: a decade below 0.01 is a third of the draws
    high = high || eps > 0.1;
    dts.insert(a.runs[i].values[1]);
    const uint32_t decimation = a.runs[i].spec.controller().matrix_decimation();
    EXPECT_GE(decimation, 1u);
    EXPECT_LE(decimation, 10u);
    EXPECT_EQ(a.runs[i].values[2], std::to_string(decimation));
  }
  EXPECT_TRUE(low && high);
  EXPECT_EQ(dts.size(), 2u);
  ExperimentSpec other = Spec(text);
  other.mutable_sweep()->set_design_seed(8);
  EXPECT_NE(ExpandSweep(other).runs[0].values, a.runs[0].values);
}

TEST(SweepDesign, HashIgnoresPlacementButNotTheRun) {
  const ExperimentSpec spec = Spec("controller { eps_c: 0.1 }");
  ExperimentSpec placed = spec;
  placed.set_run_dir("/somewhere");
  placed.set_partition("p");
  placed.set_domain_id(17);
  placed.mutable_sweep()->set_repeats(4);
  EXPECT_EQ(RunHash(spec), RunHash(placed));
  EXPECT_EQ(RunHash(spec).size(), 16u);
  ExperimentSpec seeded = spec;
  seeded.set_seed(2);
  EXPECT_NE(RunHash(spec), RunHash(seeded));
  ExperimentSpec changed = spec;
  changed.mutable_controller()->set_eps_c(0.2);
  EXPECT_NE(RunHash(spec), RunHash(changed));
}

TEST(SweepDesign, UnknownPathNamesFileLineAndTheField) {
  const std::string error = ErrorOf(
      "seed: 1\n"
      "sweep {\n"
      "  axes { path: \"controller.eps_c\" values: \"0.1\" }\n"
      "  axes { path: \"controller.epsc\" values: \"0.1\" }\n"
      "}\n");
  EXPECT_THAT(error, HasSubstr("s.pbtxt:4:10: sweep.axes[1].path"));
  EXPECT_THAT(error, HasSubstr("no field 'epsc' in direx.ControllerConfig"));
}

TEST(SweepDesign, ABadValueNamesItsAxis) {
  const std::string error = ErrorOf(
      "sweep {\n  axes {\n    path: \"controller.eps_c\"\n    values: \"0.1\"\n    values: "
      "\"fast\"\n  }\n}\n");
  EXPECT_THAT(error, HasSubstr("s.pbtxt:5:5: sweep.axes[0].values[1]"));
  EXPECT_THAT(error, HasSubstr("'fast' is not a valid double"));
}

TEST(SweepDesign, AMessageValueThatDoesNotParseNamesItsValue) {
  EXPECT_THAT(ErrorOf("sweep { axes { path: \"sim.sphere\" values: \"{diameter: 2}\" values: "
                      "\"{diam: 2}\" } }"),
              HasSubstr("sweep.axes[0].values[1]: sim.sphere={diam: 2}:1:5"));
}

TEST(SweepDesign, ARunThatIsNotAValidSpecIsRefused) {
  EXPECT_THAT(
      ErrorOf("sweep { axes { path: \"duration_s\" values: \"10\" values: \"-1\" } }"),
      HasSubstr("the run with duration_s=-1 is not a valid spec: duration_s = -1: must be in"));
}

TEST(SweepDesign, RefusesWhatIsNotAnAxis) {
  EXPECT_THAT(ErrorOf("sweep { axes { path: \"seed\" values: \"1\" } }"),
              HasSubstr("seeds come from sweep.repeats or sweep.seeds"));
  EXPECT_THAT(ErrorOf("sweep { axes { path: \"domain_id\" values: \"1\" } }"),
              HasSubstr("the sweep sets domain_id of each run itself"));
  EXPECT_THAT(ErrorOf("sweep { axes { values: \"1\" } }"),
              HasSubstr("sweep.axes[0].path: an axis needs a path"));
  EXPECT_THAT(ErrorOf("sweep {\n axes { path: \"controller.eps_c\" }\n}"),
              HasSubstr("s.pbtxt:2:2: sweep.axes[0].values: an axis needs at least one value"));
  EXPECT_THAT(ErrorOf("sweep { axes { path: \"controller.eps_c\" values: \"1\" }"
                      " axes { path: \"controller.eps_c\" values: \"2\" } }"),
              HasSubstr("is already an axis"));
  EXPECT_THAT(ErrorOf("sweep { repeats: 2 seeds: 4 }"),
              HasSubstr("sweep.repeats: give repeats or seeds"));
}

TEST(SweepDesign, ListsOfUnequalLengthAreRefused) {
  EXPECT_THAT(ErrorOf("sweep {\n design: LIST\n axes { path: \"controller.eps_c\" values: \"1\" "
                      "values: \"2\" }\n"
                      " axes { path: \"controller.eps_a\" values: \"1\" }\n}"),
              HasSubstr("s.pbtxt:4:"));
  EXPECT_THAT(
      ErrorOf("sweep { design: LIST axes { path: \"controller.eps_c\" values: \"1\" values: \"2\" }"
              " axes { path: \"controller.eps_a\" values: \"1\" } }"),
      HasSubstr("sweep.axes[1].values: 1 values, but sweep.axes[0] has 2"));
}

TEST(SweepDesign, RandomNeedsSamplesAndARange) {
  EXPECT_THAT(ErrorOf("sweep { design: RANDOM axes { path: \"controller.eps_c\" min: 0 max: 1 } }"),
              HasSubstr("sweep.samples: the random design needs samples > 0"));
  EXPECT_THAT(ErrorOf("sweep { design: RANDOM samples: 3 axes { path: \"controller.eps_c\" } }"),
              HasSubstr("sweep.axes[0].min: the random design needs values, or min < max"));
  EXPECT_THAT(ErrorOf("sweep { design: RANDOM samples: 3 axes { path: \"controller.eps_c\" min: 0 "
                      "max: 1 log_scale: true } }"),
              HasSubstr("log_scale needs min > 0"));
  EXPECT_THAT(ErrorOf("sweep { axes { path: \"controller.eps_c\" min: 0 max: 1 } }"),
              HasSubstr("are for the random design"));
}

TEST(SweepDesign, TwoValuesThatAreTheSameRunAreRefused) {
  EXPECT_THAT(
      ErrorOf("sweep { axes { path: \"controller.eps_c\" values: \"0.1\" values: \"0.10\" } }"),
      HasSubstr("the points (0.1) and (0.10) with seed 1 are the same run"));
}

TEST(SweepDesign, ErrorsFromOverridesNameTheFieldWithoutALocation) {
  ExperimentSpec spec = Spec("");
  spec.mutable_sweep()->add_axes()->set_path("controller.eps_c");
  try {
    ExpandSweep(spec, SweepLocations("s.pbtxt", "seed: 1\n"));
    FAIL() << "no error";
  } catch (const SpecError& e) {
    EXPECT_THAT(e.what(), HasSubstr("s.pbtxt: sweep.axes[0].values"));
  }
}

}  // namespace
}  // namespace direx::sweep
