#include "monitor/report.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "direx/idl/controller.pb.h"
#include "direx/idl/metric.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/sensor.pb.h"
#include "monitor/mcap_writer.h"
#include "monitor/proto_schema.h"

namespace direx::monitor {
namespace {

namespace fs = std::filesystem;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

bool IsPng(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  char magic[8] = {};
  in.read(magic, 8);
  return in && std::string(magic, 8) == std::string("\x89PNG\r\n\x1a\n", 8);
}

template <class Msg>
std::uint16_t Channel(mcap::Writer& w, const std::string& topic) {
  return w.AddChannel(w.AddSchema(Msg::descriptor()->full_name(), "protobuf",
                                  FileDescriptorSetFor(Msg::descriptor())),
                      topic, "protobuf");
}

// A synthetic 10 s run at 50 Hz: two robots driving circles, a decaying TLE,
// three motors, and NRMSE of two primitives every second.
// Without `close`, the file is copied after the last flush while the writer
// is still open: what a kill -9 leaves (no summary, no footer).
void WriteRun(const fs::path& path, bool close, std::uint64_t ticks = 500) {
  const fs::path written = close ? path : fs::path(path.string() + ".open");
  auto w = std::make_unique<mcap::Writer>(written.string());
  const auto sensors = Channel<SensorSample>(*w, "sensors");
  const auto motors = Channel<MotorCommand>(*w, "motors");
  const auto state = Channel<ControllerState>(*w, "controller_state");
  const auto metrics = Channel<Metric>(*w, "metrics");
  const std::uint64_t t0 = 1'700'000'000'000'000'000ULL;
  for (std::uint64_t tick = 0; tick < ticks; ++tick) {
    const std::uint64_t t = t0 + tick * 20'000'000ULL;
    const double s = 0.02 * static_cast<double>(tick);
    for (std::uint32_t robot = 0; robot < 2; ++robot) {
      SensorSample x;
      x.set_robot_id(robot);
      x.set_tick(tick);
      x.mutable_task()->mutable_position()->set_x((1 + robot) * std::cos(s));
      x.mutable_task()->mutable_position()->set_y((1 + robot) * std::sin(s));
      w->Write(sensors, 0, t, t - 1000, x.SerializeAsString());
      MotorCommand u;
      u.set_robot_id(robot);
      u.set_tick(tick);
      for (int k = 0; k < 3; ++k) u.add_values(std::sin(s + k));
      w->Write(motors, 0, t, t - 1000, u.SerializeAsString());
      ControllerState c;
      c.set_robot_id(robot);
      c.set_tick(tick);
      c.set_tle(std::exp(-s) + 0.1 * robot);
      w->Write(state, 0, t, t - 1000, c.SerializeAsString());
    }
    if (tick % 50 == 0) {
      for (int p = 0; p < 2; ++p) {
        Metric m;
        m.set_name("nrmse");
        m.set_value(0.5 / (1 + s) + 0.1 * p);
        (*m.mutable_labels())["primitive"] = std::to_string(p);
        w->Write(metrics, 0, t, t, m.SerializeAsString());
      }
    }
    if (!close && tick == 300) w->Flush();
  }
  w->Flush();
  if (!close) fs::copy_file(written, path);
  w.reset();
  if (!close) fs::remove(written);
}

class ReportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("direx_report_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ReportTest, PlotsEverythingFromARecording) {
  WriteRun(dir_ / "recording.mcap", true);
  const ReportResult r = WriteReport(dir_.string());
  EXPECT_EQ(r.source, "recording.mcap");
  EXPECT_FALSE(r.recording_truncated);
  EXPECT_EQ(r.messages, 500u * 6u + 20u);
  const std::string md = Slurp(r.report_path);
  for (const char* plot : {"plots/tle_r0.png", "plots/tle_r1.png", "plots/motors_motors_r0.png",
                           "plots/motors_motors_r1.png", "plots/nrmse_r0.png",
                           "plots/trajectory_r0.png", "plots/trajectory_r1.png"}) {
    EXPECT_NE(md.find(std::string("](") + plot + ")"), std::string::npos) << plot << "\n" << md;
    EXPECT_TRUE(IsPng(dir_ / plot)) << plot;
  }
  EXPECT_EQ(r.plots.size(), 7u);
  EXPECT_NE(md.find("| sensors | direx.SensorSample | 1000 |"), std::string::npos) << md;
  // The metrics files are written next to the report.
  EXPECT_NE(Slurp(dir_ / "metrics.csv").find("tle_running_mean"), std::string::npos);
  EXPECT_NE(Slurp(dir_ / "summary.json").find("\"tle_running_mean\""), std::string::npos);
  // The TLE data holds time, TLE and running mean per sample.
  std::ifstream tle(dir_ / "plots/tle_r0.dat");
  double t, e, mean;
  ASSERT_TRUE(tle >> t >> e >> mean);
  EXPECT_DOUBLE_EQ(t, 0);
  EXPECT_DOUBLE_EQ(e, 1);
  EXPECT_DOUBLE_EQ(mean, 1);
}

// A run folder named relative to the working directory (direx-monitor report RUN from the
// runs folder): gnuplot runs inside the folder, so its log must not be named relative too.
TEST_F(ReportTest, PlotsARunFolderGivenByARelativePath) {
  WriteRun(dir_ / "recording.mcap", true);
  const fs::path cwd = fs::current_path();
  fs::current_path(dir_.parent_path());
  ReportResult r;
  try {
    r = WriteReport(dir_.filename().string());
  } catch (...) {
    fs::current_path(cwd);
    throw;
  }
  fs::current_path(cwd);
  EXPECT_EQ(r.plots.size(), 7u);
  EXPECT_TRUE(IsPng(dir_ / "plots/tle_r0.png"));
}

// Long series are drawn with `every K`, at most about 4000 points of each; the data files
// keep every sample.
TEST_F(ReportTest, DrawsAtMostAboutFourThousandPointsOfALongSeries) {
  WriteRun(dir_ / "recording.mcap", true, 9000);
  WriteReport(dir_.string());
  for (const char* plot : {"tle_r0", "motors_motors_r0", "trajectory_r0"}) {
    EXPECT_NE(Slurp(dir_ / "plots" / (std::string(plot) + ".gp")).find(" every 3 using 1:2"),
              std::string::npos)
        << plot;
  }
  const std::string tle = Slurp(dir_ / "plots/tle_r0.dat");
  EXPECT_EQ(std::count(tle.begin(), tle.end(), '\n'), 9000);
  // 500 samples: drawn whole.
  fs::remove_all(dir_ / "plots");
  WriteRun(dir_ / "recording.mcap", true);
  WriteReport(dir_.string());
  EXPECT_EQ(Slurp(dir_ / "plots/tle_r0.gp").find(" every "), std::string::npos);
}

TEST_F(ReportTest, ReportsATruncatedRecording) {
  WriteRun(dir_ / "recording.mcap", false);
  const ReportResult r = WriteReport(dir_.string());
  EXPECT_TRUE(r.recording_truncated);
  EXPECT_EQ(r.messages, 500u * 6u + 20u);  // all flushed before the "kill"
  EXPECT_NE(Slurp(r.report_path).find("read up to the last complete record"), std::string::npos);
}

TEST_F(ReportTest, FallsBackToMetricsCsv) {
  std::ofstream fixed(dir_ / "metrics.csv");
  fixed << MetricsCollector::CsvHeader() << "\n";
  for (int i = 1; i <= 20; ++i) {
    fixed << i << ",0,tle,," << 1.0 / i << "\n" << i << ",0,tle_running_mean,," << 2.0 / i << "\n";
    fixed << i << ",0,nrmse,3," << 0.1 * i << "\n";
  }
  fixed.close();
  const ReportResult r = WriteReport(dir_.string());
  EXPECT_EQ(r.source, "metrics.csv");
  EXPECT_NE(Slurp(r.report_path).find("| 0 | 3 | 2 |"), std::string::npos) << Slurp(r.report_path);
  EXPECT_TRUE(IsPng(dir_ / "plots/tle_r0.png"));
  EXPECT_TRUE(IsPng(dir_ / "plots/nrmse_r0.png"));
  std::ifstream tle(dir_ / "plots/tle_r0.dat");
  double t, e, mean;
  ASSERT_TRUE(tle >> t >> e >> mean);
  EXPECT_DOUBLE_EQ(t, 1);
  EXPECT_DOUBLE_EQ(mean, 2);
  ASSERT_TRUE(tle >> t >> e >> mean);
  EXPECT_DOUBLE_EQ(t, 2);  // numeric order, not "10" after "1"
}

TEST_F(ReportTest, ErrorsNameWhatIsMissing) {
  try {
    WriteReport(dir_.string());
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("neither recording.mcap nor metrics.csv"),
              std::string::npos);
  }
  std::ofstream(dir_ / "metrics.csv") << "not,a,header\n";
  EXPECT_THROW(WriteReport(dir_.string()), std::runtime_error);

  fs::remove(dir_ / "metrics.csv");
  WriteRun(dir_ / "recording.mcap", true);
  ReportOptions o;
  o.gnuplot = "/nonexistent/gnuplot";
  try {
    WriteReport(dir_.string(), o);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("gnuplot failed on plot 'tle_r0'"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace direx::monitor
