#include "monitor/metrics.h"

#include <gtest/gtest.h>

#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "direx/idl/controller.pb.h"
#include "direx/idl/metric.pb.h"
#include "direx/idl/sensor.pb.h"

namespace direx::monitor {
namespace {

constexpr std::uint64_t kT0 = 1'700'000'000'000'000'000ULL;
constexpr std::uint64_t kMs = 1'000'000ULL;

struct Feeder {
  MetricsCollector* metrics;
  std::string bytes;  // keeps the payload alive during Add

  void Send(const char* topic, const google::protobuf::Message& m, std::uint64_t log_ns,
            std::uint64_t publish_ns = 0, std::uint64_t writer = 0) {
    bytes = m.SerializeAsString();
    ReceivedMessage r;
    r.writer_id = writer;
    r.topic = topic;
    r.type = m.GetDescriptor()->full_name();
    r.log_time_ns = log_ns;
    r.publish_time_ns = publish_ns;
    r.payload = bytes;
    metrics->Add(r);
  }
};

ControllerState State(std::uint32_t robot, std::uint64_t tick, double tle) {
  ControllerState c;
  c.set_robot_id(robot);
  c.set_tick(tick);
  c.set_tle(tle);
  c.set_tle_mean(tle / 2);
  return c;
}

TEST(Metrics, TleRunningMeanPerRobot) {
  MetricsParams p;
  p.tle_window = 4;
  MetricsCollector metrics(p);
  Feeder f{&metrics, {}};
  for (int i = 1; i <= 10; ++i) {
    f.Send("controller_state", State(0, static_cast<std::uint64_t>(i - 1), i), kT0 + i * kMs);
    f.Send("controller_state", State(1, static_cast<std::uint64_t>(i - 1), 100.0), kT0 + i * kMs);
  }
  const RobotTle& r0 = metrics.tle().at(0);
  EXPECT_EQ(r0.samples, 10u);
  EXPECT_DOUBLE_EQ(r0.running_mean(), (7 + 8 + 9 + 10) / 4.0);
  EXPECT_DOUBLE_EQ(r0.mean(), 5.5);
  EXPECT_DOUBLE_EQ(r0.min, 1);
  EXPECT_DOUBLE_EQ(r0.max, 10);
  EXPECT_DOUBLE_EQ(r0.last, 10);
  EXPECT_DOUBLE_EQ(r0.controller_mean, 5);
  EXPECT_DOUBLE_EQ(metrics.tle().at(1).running_mean(), 100.0);

  const auto s = metrics.Summary();
  EXPECT_DOUBLE_EQ(s["robots"]["0"]["tle_running_mean"].get<double>(), 8.5);
  EXPECT_EQ(s["topics"]["controller_state"]["dropped"], 0);
}

TEST(Metrics, DropsDuplicatesAndRestartsFromTickGaps) {
  MetricsCollector metrics;
  Feeder f{&metrics, {}};
  SensorSample s;
  s.set_robot_id(2);
  for (std::uint64_t tick : {0, 1, 2, 5, 6, 6, 0, 1}) {
    s.set_tick(tick);
    f.Send("sensors", s, kT0);
  }
  // Another robot on the same topic has its own tick sequence.
  s.set_robot_id(3);
  for (std::uint64_t tick : {10, 11, 12}) {
    s.set_tick(tick);
    f.Send("sensors", s, kT0);
  }
  const TopicStats& t = metrics.topics().at("sensors");
  EXPECT_EQ(t.count, 11u);
  // Ticks 3 and 4 of robot 2, and 0..9 of robot 3, whose stream started late.
  EXPECT_EQ(t.dropped, 12u);
  EXPECT_EQ(t.duplicate_or_old, 1u);
  EXPECT_EQ(t.restarts, 1u);
}

TEST(Metrics, SequenceGapsPerWriter) {
  MetricsCollector metrics;
  const std::string bytes;  // an empty message: no tick to judge
  for (auto [writer, sequence] : std::vector<std::pair<std::uint64_t, std::uint64_t>>{
           {7, 1}, {7, 2}, {9, 1}, {7, 5}, {9, 2}, {7, 6}, {7, 6}, {9, 0}}) {
    ReceivedMessage m{"health", "direx.Health", kT0, 0, bytes, true, writer, sequence};
    metrics.Add(m);
  }
  EXPECT_EQ(metrics.topics().at("health").sequence_gaps, 2u);  // writer 7 lost 3 and 4
  EXPECT_EQ(metrics.Summary()["topics"]["health"]["sequence_gaps"], 2);
}

// A keyed reader hands a burst over instance by instance: samples of one
// writer out of order are no gap once they are all in.
TEST(Metrics, SamplesOutOfOrderFillTheirGaps) {
  MetricsCollector metrics;
  const std::string bytes;
  for (auto [writer, sequence] : std::vector<std::pair<std::uint64_t, std::uint64_t>>{
           {7, 1}, {7, 3}, {7, 2}, {7, 6}, {7, 4}, {9, 2}, {9, 1}, {7, 8}}) {
    ReceivedMessage m{"sensors", "direx.SensorSample", kT0, 0, bytes, true, writer, sequence};
    metrics.Add(m);
  }
  EXPECT_EQ(metrics.topics().at("sensors").sequence_gaps, 2u);  // writer 7: 5 and 7
}

// A recorder that misses the first samples of a stream must not report 0 dropped.
TEST(Metrics, AStreamThatStartsLateCountsItsMissingStart) {
  MetricsCollector metrics;
  SensorSample s;
  s.set_tick(3);
  const std::string bytes = s.SerializeAsString();
  ReceivedMessage m{"sensors", "direx.SensorSample", kT0, 0, bytes, true, 7, 4};
  metrics.Add(m);
  EXPECT_EQ(metrics.topics().at("sensors").dropped, 3u);        // ticks 0..2
  EXPECT_EQ(metrics.topics().at("sensors").sequence_gaps, 3u);  // samples 1..3 of writer 7
  EXPECT_EQ(metrics.Summary()["topics"]["sensors"]["dropped"], 3);
}

TEST(Metrics, LateAndBadPayloads) {
  MetricsParams p;
  p.late_threshold_s = 0.1;
  MetricsCollector metrics(p);
  Feeder f{&metrics, {}};
  SensorSample s;
  s.set_tick(0);
  f.Send("sensors", s, kT0 + 50 * kMs, kT0);  // 50 ms: on time
  s.set_tick(1);
  f.Send("sensors", s, kT0 + 300 * kMs, kT0);  // 300 ms: late
  s.set_tick(2);
  f.Send("sensors", s, kT0 + 301 * kMs);  // publish time unknown: not judged

  const std::string garbage("\x10\xff\xff", 3);
  ReceivedMessage bad{"sensors", "direx.SensorSample", kT0 + 302 * kMs, 0, garbage, true};
  metrics.Add(bad);
  ReceivedMessage unwrapped{"sensors", "direx.SensorSample", kT0 + 303 * kMs, 0, "xx", false};
  metrics.Add(unwrapped);

  const TopicStats& t = metrics.topics().at("sensors");
  EXPECT_EQ(t.late, 1u);
  EXPECT_EQ(t.latency_samples, 2u);
  EXPECT_NEAR(t.latency_max_s, 0.3, 1e-9);
  EXPECT_EQ(t.bad_payload, 2u);
  EXPECT_EQ(t.count, 5u);
  EXPECT_EQ(t.dropped, 0u);
  const auto summary = metrics.Summary();
  EXPECT_NEAR(summary["topics"]["sensors"]["latency_mean_ms"].get<double>(), 175.0, 1e-6);
}

// Issue 15: 200 NaN/Inf samples with bogus ticks from a foreign writer made
// the monitor report 189,519,956 dropped. The counts follow the sim's stream.
TEST(Metrics, AForeignWritersBogusTicksDoNotCountAsDrops) {
  MetricsCollector metrics;
  Feeder f{&metrics, {}};
  constexpr std::uint64_t kSim = 11, kForeign = 99;
  SensorSample s;
  s.add_values(0.5);
  for (std::uint64_t tick = 0; tick < 300; ++tick) {
    s.set_tick(tick);
    s.set_values(0, 0.5);
    f.Send("sensors", s, kT0 + tick * kMs, 0, kSim);
    if (tick % 3 == 0) {
      SensorSample bogus;
      bogus.set_tick(189519956 + tick);
      bogus.add_values(tick % 2 ? std::numeric_limits<double>::quiet_NaN() : 1.0);
      f.Send("sensors", bogus, kT0 + tick * kMs, 0, kForeign);
    }
  }
  const TopicStats& t = metrics.topics().at("sensors");
  EXPECT_EQ(t.dropped, 0u);
  EXPECT_EQ(t.duplicate_or_old, 0u);
  EXPECT_EQ(t.nonfinite, 50u);
  EXPECT_EQ(t.other_writer_samples, 50u);
  EXPECT_EQ(metrics.Summary()["topics"]["sensors"]["other_writer_samples"], 50);
}

TEST(Metrics, TheMainStreamIsTheWriterWithTheMostSamples) {
  MetricsCollector metrics;
  Feeder f{&metrics, {}};
  SensorSample s;
  // The foreign writer comes first, with a late tick; the sim overtakes it.
  for (std::uint64_t i = 0; i < 3; ++i) {
    s.set_tick(1000000 + i);
    f.Send("sensors", s, kT0, 0, 5);
  }
  for (std::uint64_t tick = 0; tick < 10; ++tick) {
    s.set_tick(tick);
    f.Send("sensors", s, kT0 + tick * kMs, 0, 6);
  }
  const TopicStats& t = metrics.topics().at("sensors");
  EXPECT_EQ(t.dropped, 0u);
  EXPECT_EQ(t.main_writer.at(0), 6u);
  EXPECT_EQ(t.other_writer_samples, 3u);
}

TEST(Metrics, NrmsePerPrimitiveKeepsTheLastValue) {
  MetricsCollector metrics;
  Feeder f{&metrics, {}};
  Metric m;
  m.set_name("nrmse");
  m.set_robot_id(0);
  for (int i = 0; i < 3; ++i) {
    for (int primitive = 0; primitive < 2; ++primitive) {
      (*m.mutable_labels())["primitive"] = std::to_string(primitive);
      m.set_value(0.1 * primitive + 0.01 * i);
      f.Send("metrics", m, kT0 + static_cast<std::uint64_t>(i) * kMs);
    }
  }
  Metric other;  // a metric that is not NRMSE is only counted
  other.set_name("rate_hz");
  f.Send("metrics", other, kT0);
  ASSERT_EQ(metrics.nrmse().at(0).size(), 2u);
  EXPECT_DOUBLE_EQ(metrics.nrmse().at(0).at("0"), 0.02);
  EXPECT_DOUBLE_EQ(metrics.nrmse().at(0).at("1"), 0.12);
  EXPECT_DOUBLE_EQ(metrics.Summary()["nrmse"]["0"]["1"].get<double>(), 0.12);
}

// 100 Hz sensors and controller state for 3 s: the CSV has one row per metric
// and second, the rates are 100 Hz, and the TLE rows are bin means.
TEST(Metrics, CsvRowsPerTimeBin) {
  std::ostringstream csv;
  MetricsParams p;
  p.tle_window = 50;
  MetricsCollector metrics(p, &csv);
  Feeder f{&metrics, {}};
  SensorSample s;
  for (std::uint64_t tick = 0; tick < 300; ++tick) {
    const std::uint64_t t = kT0 + tick * 10 * kMs;
    s.set_tick(tick);
    f.Send("sensors", s, t, t);
    f.Send("controller_state", State(0, tick, tick < 100 ? 1.0 : 3.0), t, t);
  }
  metrics.Finish();
  EXPECT_NEAR(metrics.duration_s(), 2.99, 1e-9);
  EXPECT_NEAR(metrics.Summary()["topics"]["sensors"]["rate_hz"].get<double>(), 100.0, 1e-6);

  std::istringstream in(csv.str());
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, MetricsCollector::CsvHeader());
  std::vector<double> rates, tle, running;
  while (std::getline(in, line)) {
    std::istringstream row(line);
    std::string time, robot, metric, label, value;
    std::getline(row, time, ',');
    std::getline(row, robot, ',');
    std::getline(row, metric, ',');
    std::getline(row, label, ',');
    std::getline(row, value, ',');
    if (metric == "rate_hz" && label == "sensors") rates.push_back(std::stod(value));
    if (metric == "tle" && robot == "0") tle.push_back(std::stod(value));
    if (metric == "tle_running_mean" && robot == "0") running.push_back(std::stod(value));
  }
  ASSERT_EQ(rates.size(), 3u);
  for (double r : rates) EXPECT_DOUBLE_EQ(r, 100.0);
  ASSERT_EQ(tle.size(), 3u);
  EXPECT_DOUBLE_EQ(tle[0], 1.0);
  EXPECT_DOUBLE_EQ(tle[1], 3.0);
  EXPECT_DOUBLE_EQ(running[2], 3.0);  // the window holds only the last 50 samples
}

TEST(Metrics, RejectsBadParams) {
  MetricsParams p;
  p.tle_window = 0;
  try {
    MetricsCollector m(p);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("tle_window"), std::string::npos);
  }
  p = MetricsParams{};
  p.bin_s = 0;
  EXPECT_THROW(MetricsCollector m(p), std::invalid_argument);
}

}  // namespace
}  // namespace direx::monitor
