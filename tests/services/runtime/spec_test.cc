#include "services/runtime/spec.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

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
  EXPECT_EQ(spec.demo().messages(), 0u);     // explicit zero is kept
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
  EXPECT_THAT(error_of([] { load_spec("/nonexistent/x.pbtxt", {}); }), HasSubstr("/nonexistent/x.pbtxt"));
}

TEST(Spec, OverridesSetNestedRepeatedAndEnumFields) {
  const ExperimentSpec spec =
      load_spec("", {"demo.messages=7", "robots[0].kind=HEXAPOD", "robots[1].id=5",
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
  EXPECT_THAT(error_of([] { load_spec("", {"services[0].instances=1000000000"}); }),
              HasSubstr("services[0].instances 1000000000: more instances than robots"));
  EXPECT_THAT(error_of([] { load_spec("", {"robots[0].id=1", "robots[1].id=1"}); }),
              HasSubstr("robot id 1 appears twice"));
}

TEST(Spec, TextRoundTrip) {
  const ExperimentSpec spec = load_spec("", {"demo.messages=9"});
  ExperimentSpec again;
  merge_spec_text(to_text(spec), "roundtrip", again);
  EXPECT_EQ(again.SerializeAsString(), spec.SerializeAsString());
}

}  // namespace
}  // namespace direx
