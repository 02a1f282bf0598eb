#include "services/runtime/spec.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "services/runtime/spec_check.h"

namespace direx {
namespace {

using ::testing::HasSubstr;

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + name;
  std::ofstream(path) << text;
  return path;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const SpecError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(Spec, DefaultsComeFromTheDefaultsFileAndGetOneSphere) {
  const ExperimentSpec spec = load_spec("", {});
  EXPECT_EQ(spec.demo().messages(), 1000u);
  EXPECT_EQ(spec.network().participant_lease_s(), 5);
  ASSERT_EQ(spec.robots_size(), 1);
  EXPECT_EQ(spec.robots(0).kind(), SPHERE);
}

TEST(Spec, FileOverridesDefaultsEvenWithZero) {
  const auto path = write_temp("zero.pbtxt", "demo { messages: 0 }\nduration_s: 3.5\n");
  const ExperimentSpec spec = load_spec(path, {});
  EXPECT_EQ(spec.demo().messages(), 0u);        // explicit zero is kept
  EXPECT_EQ(spec.demo().payload_bytes(), 64u);  // untouched default
  EXPECT_EQ(spec.duration_s(), 3.5);
}

TEST(Spec, TypoInFieldNameNamesFileLineColumnAndField) {
  const auto path = write_temp("typo.pbtxt", "name: \"x\"\ndemo {\n  mesages: 5\n}\n");
  const std::string error = error_of([&] { load_spec(path, {}); });
  EXPECT_THAT(error, HasSubstr("typo.pbtxt:3:3"));
  EXPECT_THAT(error, HasSubstr("mesages"));
  EXPECT_THAT(error, HasSubstr("direx.DemoConfig"));
}

TEST(Spec, SyntaxErrorNamesFileLineAndColumn) {
  const auto path = write_temp("syntax.pbtxt", "name: \"x\"\nseed: 3\ndemo { messages: 5\n");
  const std::string error = error_of([&] { load_spec(path, {}); });
  EXPECT_THAT(error, HasSubstr("syntax.pbtxt:4:1"));
}

TEST(Spec, MissingFileIsNamed) {
  EXPECT_THAT(error_of([] { load_spec("/nonexistent/x.pbtxt", {}); }),
              HasSubstr("/nonexistent/x.pbtxt"));
}

TEST(Spec, OverridesSetNestedRepeatedAndEnumFields) {
  const ExperimentSpec spec = load_spec(
      "", {"demo.messages=7", "robots[0].kind=HEXAPOD", "robots[1].id=5",
           "network.interfaces=127.0.0.1, 127.0.0.2", "name=run a", "sim.sphere={diameter: 2}"});
  EXPECT_EQ(spec.demo().messages(), 7u);
  ASSERT_EQ(spec.robots_size(), 2);
  EXPECT_EQ(spec.robots(0).kind(), HEXAPOD);
  EXPECT_EQ(spec.robots(1).id(), 5u);
  ASSERT_EQ(spec.network().interfaces_size(), 2);
  EXPECT_EQ(spec.network().interfaces(1), "127.0.0.2");
  EXPECT_EQ(spec.name(), "run a");
  EXPECT_EQ(spec.sim().sphere().diameter(), 2);
}

TEST(Spec, BadOverridesNameTheProblem) {
  EXPECT_THAT(error_of([] { load_spec("", {"demo.mesages=3"}); }),
              HasSubstr("no field 'mesages' in direx.DemoConfig"));
  EXPECT_THAT(error_of([] { load_spec("", {"demo.messages=lots"}); }),
              HasSubstr("'lots' is not a valid uint32"));
  EXPECT_THAT(error_of([] { load_spec("", {"robots[3].id=1"}); }), HasSubstr("index 3"));
  EXPECT_THAT(error_of([] { load_spec("", {"robots.id=1"}); }), HasSubstr("give an index"));
  EXPECT_THAT(error_of([] { load_spec("", {"demo"}); }), HasSubstr("expected path=value"));
  EXPECT_THAT(error_of([] { load_spec("", {"seed.x=1"}); }), HasSubstr("is not a message"));
}

TEST(Spec, ValidationNamesTheField) {
  EXPECT_THAT(error_of([] { load_spec("", {"domain_id=240"}); }), HasSubstr("domain_id"));
  for (const char* bad : {"duration_s=nan", "duration_s=inf", "duration_s=-1"})
    EXPECT_THAT(error_of([&] { load_spec("", {bad}); }), HasSubstr("duration_s")) << bad;
  EXPECT_THAT(error_of([] {
                load_spec("", {"services[0]={name: \"sim\" binary: \"direx-sim\"}",
                               "services[0].instances=1000000000"});
              }),
              HasSubstr("services[0].instances = 1000000000: must be in [0, 256]"));
  EXPECT_THAT(error_of([] {
                load_spec("", {"services[0]={name: \"sim\" binary: \"direx-sim\"}",
                               "services[0].instances=2"});
              }),
              HasSubstr("services[0].instances = 2: more instances than robots (1)"));
  EXPECT_THAT(error_of([] {
                load_spec("", {"robots[0].id=1", "robots[1].id=1"});
              }),
              HasSubstr("robots[1].id = 1: robot id appears twice"));
}

// The rows of issue 15's table that are spec values: each is refused naming
// where it was written, the field, the value and what is allowed.
TEST(SpecRanges, AValueInTheFileNamesFileLineFieldValueAndRange) {
  const auto path = write_temp("bad_dt.pbtxt", "name: \"x\"\nsim {\n  control_dt: -0.01\n}\n");
  const std::string error = error_of([&] { load_spec(path, {}); });
  EXPECT_THAT(error, HasSubstr("bad_dt.pbtxt:3:3: sim.control_dt = -0.01: must be in (0, 10] "
                               "(0 keeps the default)"));
  EXPECT_THAT(error, HasSubstr("\n      control_dt: -0.01\n      ^"));
}

TEST(SpecRanges, AValueFromSetNamesTheOverride) {
  EXPECT_THAT(
      error_of([] { load_spec("", {"sim.gravity=inf"}); }),
      HasSubstr("--set sim.gravity=inf: sim.gravity = inf: is not finite; allowed: in (0, 1000]"));
  EXPECT_THAT(
      error_of([] { load_spec("", {"sim.sphere={diameter: nan}"}); }),
      HasSubstr("--set sim.sphere={diameter: nan}: sim.sphere.diameter = nan: is not a number"));
  // The override wins over the file line it replaced.
  const auto path = write_temp("good_dt.pbtxt", "sim { control_dt: 0.01 }\n");
  EXPECT_THAT(error_of([&] { load_spec(path, {"sim.control_dt=1e6"}); }),
              HasSubstr("--set sim.control_dt=1e6: sim.control_dt = 1000000: must be in (0, 10]"));
}

TEST(SpecRanges, EveryRowOfTheTableIsRefused) {
  const std::vector<std::pair<std::string, std::string>> rows = {
      {"sim.control_dt=-0.01", "sim.control_dt = -0.01"},
      {"sim.control_dt=1e6", "sim.control_dt = 1000000"},
      {"sim.gravity=inf", "sim.gravity = inf"},
      {"sim.sphere.diameter=nan", "sim.sphere.diameter = nan"},
      {"controller.eps_c=nan", "controller.eps_c = nan: is not a number; allowed: in [0, 5]"},
      {"controller.noise.strength=nan", "controller.noise.strength = nan"},
      {"sim.sensor_noise=nan", "sim.sensor_noise = nan"},
      {"sim.real_time_factor=nan", "sim.real_time_factor = nan"},
      {"sim.real_time_factor=-1", "sim.real_time_factor = -1: must be in [0, 1000000]"},
      {"log_level=loud", "log_level = \"loud\": is not one of trace, debug, info, warn, error"},
      {"duration_s=nan", "duration_s = nan"},
      {"duration_s=-1", "duration_s = -1"},
      {"domain_id=240", "domain_id = 240: must be in [0, 232]"},
      {"name=../up", "name = \"../up\": must be one path component"},
      {"services[0]={name: \"sh\" binary: \"../../bin/sh\"}",
       "services[0].binary = \"../../bin/sh\""},
      {"services[0]={binary: \"direx-sim\"}",
       "services[0].name = \"\": must be one path component"},
      {"sim.integrator=euler", "sim.integrator = \"euler\": is not one of semi_explicit_euler"},
      // No annotation: still finite.
      {"sim.contact.tangential_stiffness=nan",
       "sim.contact.tangential_stiffness = nan: is not a number"},
  };
  for (const auto& [set, expected] : rows) {
    EXPECT_THAT(error_of([&] { load_spec("", {set}); }),
                HasSubstr("--set " + set + ": " + expected))
        << set;
  }
}

TEST(SpecRanges, TooManyRobotsPointsAtTheFirstOneTooMany) {
  std::string text;
  for (int i = 0; i < 300; ++i) text += "robots { id: " + std::to_string(i) + " }\n";
  const auto path = write_temp("crowd.pbtxt", text);
  EXPECT_THAT(
      error_of([&] { load_spec(path, {}); }),
      HasSubstr("crowd.pbtxt:257:1: robots[256] has 300 elements; at most 256 are allowed"));
}

TEST(SpecRanges, AnEnumNumberWithoutANameIsRefused) {
  ExperimentSpec spec = load_spec("", {});
  spec.mutable_robots(0)->set_kind(static_cast<RobotKind>(7));
  const auto violations = check_ranges(spec);
  ASSERT_EQ(violations.size(), 1u);
  EXPECT_EQ(path_text(violations[0].path), "robots[0].kind");
  EXPECT_THAT(violations[0].message, HasSubstr("= 7: not a value of RobotKind (SPHERE, HEXAPOD)"));
}

TEST(SpecRanges, ZeroKeepsTheDefaultAndUnsetOptionalsAreNotChecked) {
  ExperimentSpec spec = load_spec("", {"sim.control_dt=0", "sim.integrator="});
  EXPECT_TRUE(check_ranges(spec).empty());
  spec.mutable_controller()->set_eps_c(0);  // set on purpose: in [0, 5]
  EXPECT_TRUE(check_ranges(spec).empty());
  spec.mutable_controller()->mutable_sox()->set_clip_model(std::numeric_limits<double>::infinity());
  EXPECT_TRUE(check_ranges(spec).empty()) << "clip_model allows inf";
}

TEST(SpecRanges, EveryShippedSpecIsInRange) {
  int checked = 0;
  for (const auto& entry :
       std::filesystem::recursive_directory_iterator(DIREX_SOURCE_DIR "/deploy/experiments")) {
    if (entry.path().extension() != ".pbtxt") continue;
    EXPECT_NO_THROW(load_spec(entry.path().string(), {})) << entry.path();
    ++checked;
  }
  EXPECT_GT(checked, 5);
}

TEST(Spec, TextRoundTrip) {
  const ExperimentSpec spec = load_spec("", {"demo.messages=9"});
  ExperimentSpec again;
  merge_spec_text(to_text(spec), "roundtrip", again);
  EXPECT_EQ(again.SerializeAsString(), spec.SerializeAsString());
}

// Issue 16: a runtime parameter is checked by the same annotations as a spec.
TEST(SpecRanges, OneNumberFieldIsCheckedByItsPathAsInASpec) {
  const auto* type = ControllerConfig::descriptor();
  EXPECT_EQ(check_number_field(type, "eps_c", 0.5), "");
  EXPECT_EQ(check_number_field(type, "eps_c", 5), "");
  EXPECT_EQ(check_number_field(type, "eps_c", 5.5), "eps_c = 5.5: must be in [0, 5]");
  EXPECT_EQ(check_number_field(type, "noise.strength", 11),
            "noise.strength = 11: must be in [0, 10]");
  EXPECT_EQ(check_number_field(type, "noise.tau", 0), "noise.tau = 0: must be in (0, 1]");
  EXPECT_THAT(check_number_field(type, "eps_a", std::nan("")), HasSubstr("is not a number"));
  EXPECT_THROW(check_number_field(type, "no_such", 1), std::invalid_argument);
  EXPECT_THROW(check_number_field(type, "noise", 1), std::invalid_argument);         // a message
  EXPECT_THROW(check_number_field(type, "warmup_steps", 1), std::invalid_argument);  // an int
  EXPECT_THROW(check_number_field(type, "eps_c.x", 1), std::invalid_argument);
}

}  // namespace
}  // namespace direx
