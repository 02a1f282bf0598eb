// run_summary.json of synthetic trajectories: motion in body lengths read from the
// spec, travel apart from sway for the hexapod too, and nothing placement-dependent.
#include "monitor/run_summary.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace direx::monitor {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;

// 60 s at 100 Hz: x(t) = drift t + a sin(2 pi f t); 6 sensors (ω = 0).
Trajectory Line(double drift, double a, double f) {
  Trajectory tr;
  tr.num_sensors = 6;
  tr.num_motors = 3;
  for (int k = 0; k < 6000; ++k) {
    const double t = 0.01 * k;
    tr.t.push_back(t);
    tr.px.push_back(drift * t + a * std::sin(2 * kPi * f * t));
    tr.py.push_back(0);
    tr.pz.push_back(0.3);
    tr.vx.push_back(drift + a * 2 * kPi * f * std::cos(2 * kPi * f * t));
    tr.vy.push_back(0);
    tr.speed.push_back(std::fabs(tr.vx.back()));
    tr.up_z.push_back(1);
    for (auto* v : {&tr.tle, &tr.xi_sq, &tr.tle_mean, &tr.xi_sq_mean}) v->push_back(0.1);
    for (int i = 0; i < 6; ++i) {
      tr.sensors.push_back(0.01 * ((k + i) % 7));
      tr.clean.push_back(0.01 * ((k + i) % 7));
    }
    for (int j = 0; j < 3; ++j) tr.motors.push_back(0);
  }
  return tr;
}

std::string Dir(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

TEST(RunSummary, HexapodSwayInPlaceIsNotTravel) {
  // The old hexapod "mean_speed" was the mean |v| (0.16 L/s here), reported as if it
  // travelled; the trunk goes nowhere.
  ExperimentSpec spec;
  auto* robot = spec.add_robots();
  robot->set_id(0);
  robot->set_kind(HEXAPOD);
  const std::string dir = Dir("summary_hexapod");
  const nlohmann::json s = summarize_run(dir, spec, {{0, Line(0.0, 0.02, 2.0)}});
  const nlohmann::json& r = s["robots"][0];
  EXPECT_FALSE(r.contains("mean_speed"));
  EXPECT_LT(r["travel_L_per_s"].get<double>(), 0.001);
  EXPECT_LT(r["travel_windowed_L_per_s"].get<double>(), 0.01);
  EXPECT_GT(r["sway_rms_L_per_s"].get<double>(), 0.15);
  EXPECT_TRUE(r["onset_s"].is_null());
}

TEST(RunSummary, SpeedsAreInDiametersOfTheSpecsSphere) {
  // 0.3 m/s is 0.3 L/s for the default 1 m sphere and 0.15 L/s for a 2 m one: below the
  // 0.2 L/s threshold, so only the small sphere rolls.
  ExperimentSpec spec;
  spec.add_robots()->set_id(0);
  const nlohmann::json small = summarize_run(Dir("summary_small"), spec, {{0, Line(0.3, 0, 1)}});
  spec.mutable_sim()->mutable_sphere()->set_diameter(2.0);
  const nlohmann::json big = summarize_run(Dir("summary_big"), spec, {{0, Line(0.3, 0, 1)}});
  EXPECT_EQ(small["robots"][0]["body_length_m"].get<double>(), 1.0);
  EXPECT_EQ(big["robots"][0]["body_length_m"].get<double>(), 2.0);
  EXPECT_NEAR(small["robots"][0]["travel_L_per_s"].get<double>(), 0.3, 1e-3);
  EXPECT_NEAR(big["robots"][0]["travel_L_per_s"].get<double>(), 0.15, 1e-3);
  EXPECT_FALSE(small["robots"][0]["onset_s"].is_null());
  EXPECT_TRUE(big["robots"][0]["onset_s"].is_null());
}

TEST(RunSummary, TheFileNamesNoPathAndIsTheSameInAnyFolder) {
  ExperimentSpec spec;
  spec.add_robots()->set_id(0);
  const std::string a = Dir("summary_place_a"), b = Dir("summary_place_b");
  summarize_run(a, spec, {{0, Line(0.5, 0.01, 3)}});
  summarize_run(b, spec, {{0, Line(0.5, 0.01, 3)}});
  auto slurp = [](const std::string& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  const std::string text = slurp(a + "/run_summary.json");
  EXPECT_EQ(text, slurp(b + "/run_summary.json"));
  EXPECT_EQ(text.find(::testing::TempDir()), std::string::npos);
}

}  // namespace
}  // namespace direx::monitor
