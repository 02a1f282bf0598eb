// The gaps of a recording set: missing sim steps per robot and topic, across
// segments that overlap, with the tail from services.json, and held runs.
#include "monitor/gaps.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "monitor/mcap_writer.h"
#include "monitor/proto_schema.h"
#include "monitor/segments.h"

namespace direx::monitor {
namespace {

namespace fs = std::filesystem;

SensorSample Sample(uint32_t robot, uint64_t step, bool held = false) {
  SensorSample s;
  s.set_robot_id(robot);
  s.set_step(step);
  s.set_tick(step);
  if (!held) s.set_command_source("controller");
  return s;
}

TEST(GapsTest, MissingStepsAcrossOverlappingSegmentsAndTheTail) {
  GapFinder f(0.01, 4);
  // Segment 0: steps 0..99; segment 1 (a restarted recorder, with history): 90..149, then
  // 200..299. Robot 1 only to 279; the sim took 300 steps.
  for (uint64_t s = 0; s < 100; ++s) f.on_sensors(Sample(0, s));
  for (uint64_t s = 90; s < 150; ++s) f.on_sensors(Sample(0, s));
  for (uint64_t s = 200; s < 300; ++s) f.on_sensors(Sample(0, s));
  for (uint64_t s = 0; s < 280; ++s) f.on_sensors(Sample(1, s));
  const std::vector<StepGap> gaps = f.recording_gaps(300);
  ASSERT_EQ(gaps.size(), 2u);
  EXPECT_EQ(gaps[0].robot, 0u);
  EXPECT_EQ(gaps[0].from_step, 150u);
  EXPECT_EQ(gaps[0].to_step, 199u);
  EXPECT_EQ(gaps[0].samples, 50u);
  EXPECT_EQ(gaps[1].robot, 1u);
  EXPECT_EQ(gaps[1].from_step, 280u);
  EXPECT_EQ(gaps[1].to_step, 299u);
  // Without the sim's count the tail is not known.
  EXPECT_EQ(f.recording_gaps(0).size(), 1u);
}

TEST(GapsTest, PosesAreCheckedAtTheirDecimation) {
  GapFinder f(0.01, 4);
  for (uint64_t s = 0; s <= 40; s += 4)
    if (s < 12 || s > 24) {
      PoseFrame p;
      p.set_robot_id(3);
      p.set_step(s);
      f.on_poses(p);
    }
  const std::vector<StepGap> gaps = f.recording_gaps(44);
  ASSERT_EQ(gaps.size(), 1u);
  EXPECT_EQ(gaps[0].topic, "poses");
  EXPECT_EQ(gaps[0].from_step, 12u);
  EXPECT_EQ(gaps[0].to_step, 24u);
  EXPECT_EQ(gaps[0].samples, 4u);  // 12, 16, 20, 24
}

TEST(GapsTest, HeldRunsFromTheCommandSource) {
  GapFinder f(0.01, 4);
  for (uint64_t s = 0; s < 100; ++s) {
    // Steps 40..59 held (their samples are 41..60), and a short hold at 80.
    const bool held = (s >= 41 && s <= 60) || s == 81;
    f.on_sensors(Sample(0, s, held));
  }
  const std::vector<StepGap> held = f.held_runs();
  ASSERT_EQ(held.size(), 1u);
  EXPECT_EQ(held[0].topic, "motors");
  EXPECT_EQ(held[0].from_step, 40u);
  EXPECT_EQ(held[0].to_step, 59u);
  const nlohmann::json report = f.Report(100, 1);
  EXPECT_EQ(report["held_steps"]["0"], 21);
  EXPECT_TRUE(report["gaps"].empty());
  EXPECT_DOUBLE_EQ(report["held"][0]["from_t"].get<double>(), 0.4);
}

TEST(GapsTest, FindGapsReadsEverySegmentAndTheSimStepsOfTheRun) {
  const fs::path dir = fs::path(::testing::TempDir()) / "gaps_set";
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto write = [&](const std::string& path, uint64_t from, uint64_t to, bool close) {
    // A killed recorder's file is the bytes flushed so far: a copy taken after Flush().
    const std::string written = close ? path : path + ".open";
    auto w = std::make_unique<mcap::Writer>(written);
    const auto* d = SensorSample::descriptor();
    const auto schema = w->AddSchema(d->full_name(), "protobuf", FileDescriptorSetFor(d));
    const auto channel = w->AddChannel(schema, "sensors", "protobuf");
    for (uint64_t s = from; s < to; ++s)
      w->Write(channel, static_cast<uint32_t>(s), s + 1, s + 1, Sample(0, s).SerializeAsString());
    if (close) {
      w->Close();
    } else {
      w->Flush();
      fs::copy_file(written, path);
      // As a kill -9 leaves it: no footer, half a record at the end.
      std::ofstream(path, std::ios::app | std::ios::binary) << "\x05garbage";
    }
  };
  EXPECT_EQ(next_segment_files(dir.string()).index, 0);
  write(segment_files(dir.string(), 0).recording, 0, 500, false);
  EXPECT_EQ(next_segment_files(dir.string()).index, 1);
  EXPECT_EQ(next_segment_files(dir.string()).summary, (dir / "summary-1.json").string());
  write(segment_files(dir.string(), 1).recording, 600, 1000, true);
  std::ofstream(dir / "services.json") << R"({"sim_steps": 1200})";
  EXPECT_EQ(recording_segments(dir.string()).size(), 2u);
  const nlohmann::json r = find_gaps(dir.string(), 0.01, 4);
  EXPECT_EQ(r["segments"], 2);
  ASSERT_EQ(r["gaps"].size(), 2u) << r.dump();
  EXPECT_EQ(r["gaps"][0]["from_step"], 500);
  EXPECT_EQ(r["gaps"][0]["to_step"], 599);
  EXPECT_EQ(r["gaps"][1]["from_step"], 1000);
  EXPECT_EQ(r["gaps"][1]["to_step"], 1199);
}

}  // namespace
}  // namespace direx::monitor
