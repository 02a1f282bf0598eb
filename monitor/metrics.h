// Run metrics from a stream of received messages, without DDS: time-loop
// error (TLE) per robot with running means, NRMSE per stored behaviour,
// message rates, latency, late, dropped, out-of-order and bad-payload counts.
//
// The live recorder and the offline report feed the same collector, the one
// from the bus and the other from a recording, so both produce the same
// metrics.csv and summary.json.
//
// metrics.csv is long format, one row per metric and time bin:
//   time_s,robot_id,metric,label,value
// time_s is the end of the bin, in seconds since the first message's log
// time; robot_id is empty for per-topic metrics, whose label is the topic.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

namespace direx::monitor {

// Fixed parameters of the metrics computation.
struct MetricsParams {
  // Window of the running mean of the TLE, in controller samples.
  std::size_t tle_window = 1000;
  // A message whose log time exceeds its publish time by more than this is late.
  double late_threshold_s = 0.1;
  // Width of the time bins of metrics.csv.
  double bin_s = 1.0;
};

// One message as the monitor received it. `valid` is false when the bus could
// not even unwrap the bytes (then they are counted as a bad payload).
struct ReceivedMessage {
  std::string_view topic;
  std::string_view type;  // protobuf full name
  std::uint64_t log_time_ns = 0;
  std::uint64_t publish_time_ns = 0;  // 0 = unknown
  std::string_view payload;
  bool valid = true;
  // The writer and its sample sequence number (1, 2, ... per writer), when
  // the bus provides them; 0 = unknown. Gaps are samples the middleware lost.
  std::uint64_t writer_id = 0;
  std::uint64_t writer_sequence = 0;
};

// Per-topic counters.
struct TopicStats {
  std::string type;
  std::uint64_t count = 0;
  std::uint64_t bytes = 0;
  std::uint64_t bad_payload = 0;
  std::uint64_t late = 0;
  // Ticks that never arrived: the sum of gaps in consecutive ticks per robot,
  // counting from tick 0 of each episode, so a stream that starts late counts
  // too (for the per-step types SensorSample, MotorCommand, ControllerState).
  std::uint64_t dropped = 0;
  // Samples lost between a writer and us: gaps in its sequence numbers,
  // counting from 1, so a writer first heard late counts too (any type). A
  // sample that comes after a later one of its writer fills its gap: a keyed
  // reader hands over a burst instance by instance, not in writing order.
  std::uint64_t sequence_gaps = 0;
  std::map<std::uint64_t, std::uint64_t> last_sequence;  // per writer: the highest
  std::map<std::uint64_t, std::uint64_t> missing;        // per writer: gaps not filled yet
  std::uint64_t duplicate_or_old = 0;                    // tick not after the robot's last one
  std::uint64_t restarts = 0;  // tick went back by more than one (episode reset)
  std::uint64_t first_log_time_ns = 0;
  std::uint64_t last_log_time_ns = 0;
  double latency_sum_s = 0;
  double latency_max_s = 0;
  std::uint64_t latency_samples = 0;
  // Ticks are followed per robot and writer; dropped, duplicate_or_old and
  // restarts are those of each robot's main writer (the one with the most
  // samples: the sim's own stream), so that a foreign writer's bogus ticks
  // cannot make the counts (issue 15: 189,519,956 "dropped").
  struct TickStream {
    std::uint64_t last = 0;
    std::uint64_t samples = 0;
    std::uint64_t dropped = 0;
    std::uint64_t duplicate_or_old = 0;
    std::uint64_t restarts = 0;
  };
  std::map<std::uint32_t, std::map<std::uint64_t, TickStream>> tick_streams;  // robot -> writer
  std::map<std::uint32_t, std::uint64_t> main_writer;                         // robot -> writer
  std::uint64_t tracked = 0;               // per-step samples followed
  std::uint64_t main_samples = 0;          // of those, from the robots' main writers
  std::uint64_t other_writer_samples = 0;  // tracked - main_samples
  std::uint64_t nonfinite = 0;  // sensor samples with a NaN or infinite value: not followed
  std::uint64_t bin_count = 0;  // messages in the open bin
};

// Per-robot TLE statistics.
struct RobotTle {
  std::uint64_t samples = 0;
  double last = 0;
  double sum = 0;  // over the whole run
  double min = 0;
  double max = 0;
  double controller_mean = 0;  // the controller's own running mean (tle_mean)
  double xi_norm2_last = 0;
  // Running mean over the last `tle_window` samples (ring buffer).
  std::vector<double> window;
  std::size_t window_next = 0;
  std::size_t window_filled = 0;
  double window_sum = 0;
  // Open bin.
  double bin_sum = 0;
  std::uint64_t bin_samples = 0;

  double mean() const { return samples ? sum / static_cast<double>(samples) : 0.0; }
  double running_mean() const {
    return window_filled ? window_sum / static_cast<double>(window_filled) : 0.0;
  }
};

class MetricsCollector {
 public:
  // Rows of metrics.csv go to `csv` as time bins close (null: no CSV); the
  // header is written at once and the stream's precision set to 10 digits.
  explicit MetricsCollector(MetricsParams params = {}, std::ostream* csv = nullptr);
  ~MetricsCollector();
  MetricsCollector(const MetricsCollector&) = delete;
  MetricsCollector& operator=(const MetricsCollector&) = delete;

  // Accounts one message. Known direx types are decoded; bad bytes are
  // counted, never thrown.
  void Add(const ReceivedMessage& message);
  // Closes the open time bin (writes its rows). Call once at the end.
  void Finish();

  // summary.json: totals per topic, TLE per robot, last NRMSE per primitive.
  nlohmann::json Summary() const;

  const MetricsParams& params() const { return params_; }
  const std::map<std::string, TopicStats, std::less<>>& topics() const { return topics_; }
  const std::map<std::uint32_t, RobotTle>& tle() const { return tle_; }
  // Last NRMSE per robot and primitive label.
  const std::map<std::uint32_t, std::map<std::string, double>>& nrmse() const { return nrmse_; }
  std::uint64_t message_count() const { return messages_; }
  double duration_s() const;

  static const char* CsvHeader() { return "time_s,robot_id,metric,label,value"; }

 private:
  struct Decoders;
  void CloseBin();
  void TrackTick(TopicStats& topic, std::uint32_t robot, std::uint64_t writer, std::uint64_t tick);
  void AddTle(std::uint32_t robot, double tle, double controller_mean, double xi_norm2);

  MetricsParams params_;
  std::ostream* csv_;
  std::unique_ptr<Decoders> decoders_;
  std::map<std::string, TopicStats, std::less<>> topics_;
  std::map<std::uint32_t, RobotTle> tle_;
  std::map<std::uint32_t, std::map<std::string, double>> nrmse_;
  std::map<std::uint32_t, std::map<std::string, double>> bin_nrmse_;
  std::uint64_t messages_ = 0;
  std::uint64_t t0_ns_ = 0;
  std::uint64_t last_ns_ = 0;
  std::uint64_t bin_index_ = 0;  // the open bin is [index, index + 1) * bin_s
  bool finished_ = false;
};

}  // namespace direx::monitor
