#include "services/controller/controller_config.h"

#include <gmock/gmock.h>
#include <google/protobuf/text_format.h>
#include <gtest/gtest.h>

#include <stdexcept>

namespace direx::controller {
namespace {

using ::testing::HasSubstr;

direx::ControllerConfig Parse(const std::string& text) {
  direx::ControllerConfig c;
  EXPECT_TRUE(google::protobuf::TextFormat::ParseFromString(text, &c)) << text;
  return c;
}

TEST(ControllerConfig, UnsetFieldsKeepDefaults) {
  const Params p = ParamsFromConfig(Parse(""), 6, 3, 0.01, 7);
  const Params d;
  EXPECT_EQ(p.form, Form::kSox);
  EXPECT_EQ(p.sox.eps_c, d.sox.eps_c);
  EXPECT_EQ(p.sox.causeaware, 0.01);
  EXPECT_EQ(p.running_mean_s, 10.0);
  EXPECT_EQ(p.num_sensors, 6);
  EXPECT_EQ(p.seed, 7u);
}

TEST(ControllerConfig, ExplicitZeroIsKept) {
  const Params p =
      ParamsFromConfig(Parse("eps_c: 0 sox { use_extended_model: false }"), 6, 3, 0.01, 1);
  EXPECT_EQ(p.sox.eps_c, 0.0);
  EXPECT_FALSE(p.sox.use_extended_model);
  EXPECT_EQ(p.sox.causeaware, 0.0);  // spec default without the extended model
}

TEST(ControllerConfig, MotorSpaceFields) {
  const Params p =
      ParamsFromConfig(Parse("form: MOTOR_SPACE eps_c: 0.2 init_feedback_strength: 1.1 "
                             "motor { root_e: 3 adapt_rate: 0.001 use_sd: true }"),
                       6, 3, 0.01, 1);
  EXPECT_EQ(p.form, Form::kMotorSpace);
  EXPECT_EQ(p.motor.eps_c, 0.2);
  EXPECT_EQ(p.motor.c_init, 1.1);
  EXPECT_EQ(p.motor.root_e, 3);
  EXPECT_TRUE(p.motor.use_sd);
}

TEST(ControllerConfig, BadValueNamesField) {
  try {
    ParamsFromConfig(Parse("sox { damping: 3 }"), 6, 3, 0.01, 1);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("sox.damping"));
  }
  try {
    NoiseFromConfig(Parse("noise { tau: 2 }"), 1);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_THAT(e.what(), HasSubstr("tau"));
  }
}

TEST(ControllerConfig, Noise) {
  const SensorNoiseParams n = NoiseFromConfig(Parse("noise { kind: NONE }"), 3);
  EXPECT_EQ(n.kind, SensorNoiseParams::Kind::kNone);
  const SensorNoiseParams c = NoiseFromConfig(Parse("noise { strength: 0.05 tau: 0.25 }"), 3);
  EXPECT_EQ(c.kind, SensorNoiseParams::Kind::kColoredUniform);
  EXPECT_EQ(c.strength, 0.05);
  EXPECT_EQ(c.tau, 0.25);
  EXPECT_EQ(c.seed, 3u);
}

}  // namespace
}  // namespace direx::controller
