#include "monitor/metrics.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "direx/idl/controller.pb.h"
#include "direx/idl/metric.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/sensor.pb.h"

namespace direx::monitor {

// Reused messages of the types the collector understands.
struct MetricsCollector::Decoders {
  SensorSample sensor;
  MotorCommand motor;
  ControllerState state;
  Metric metric;
};

namespace {

template <class Msg>
bool ParseInto(Msg* m, std::string_view bytes) {
  return m->ParseFromArray(bytes.data(), static_cast<int>(bytes.size()));
}

}  // namespace

MetricsCollector::MetricsCollector(MetricsParams params, std::ostream* csv)
    : params_(params), csv_(csv), decoders_(std::make_unique<Decoders>()) {
  if (params_.tle_window == 0) throw std::invalid_argument("metrics: tle_window must be > 0");
  if (!(params_.bin_s > 0)) throw std::invalid_argument("metrics: bin_s must be > 0");
  if (!(params_.late_threshold_s >= 0)) {
    throw std::invalid_argument("metrics: late_threshold_s must be >= 0");
  }
  if (csv_ != nullptr) {
    csv_->precision(10);
    *csv_ << CsvHeader() << '\n';
  }
}

MetricsCollector::~MetricsCollector() = default;

double MetricsCollector::duration_s() const {
  return messages_ ? static_cast<double>(last_ns_ - t0_ns_) * 1e-9 : 0.0;
}

void MetricsCollector::TrackTick(TopicStats& topic, std::uint32_t robot, std::uint64_t writer,
                                 std::uint64_t tick) {
  using Stream = TopicStats::TickStream;
  auto& streams = topic.tick_streams[robot];
  auto [it, first] = streams.try_emplace(writer);
  Stream& s = it->second;
  const Stream before = s;
  if (first) {
    // Episodes count ticks from 0: a stream that starts later lost its start.
    s.dropped += tick;
    s.last = tick;
  } else if (tick == s.last + 1) {
    s.last = tick;
  } else if (tick > s.last + 1) {
    s.dropped += tick - s.last - 1;
    s.last = tick;
  } else if (tick + 1 < s.last) {
    // A jump back: a new episode restarted the tick count (from 0).
    ++s.restarts;
    s.dropped += tick;
    s.last = tick;
  } else {
    ++s.duplicate_or_old;
  }
  ++s.samples;
  ++topic.tracked;
  auto apply = [&](const Stream& plus, const Stream& minus) {
    topic.dropped += plus.dropped - minus.dropped;
    topic.duplicate_or_old += plus.duplicate_or_old - minus.duplicate_or_old;
    topic.restarts += plus.restarts - minus.restarts;
    topic.main_samples += plus.samples - minus.samples;
  };
  const auto main = topic.main_writer.find(robot);
  if (main == topic.main_writer.end()) {
    topic.main_writer[robot] = writer;
    apply(s, Stream{});
  } else if (main->second == writer) {
    apply(s, before);
  } else if (const Stream& current = streams.at(main->second); s.samples > current.samples) {
    // This writer has become the robot's main stream.
    apply(Stream{}, current);
    apply(s, Stream{});
    main->second = writer;
  }
  topic.other_writer_samples = topic.tracked - topic.main_samples;
}

void MetricsCollector::AddTle(std::uint32_t robot, double tle, double controller_mean,
                              double xi_norm2) {
  RobotTle& r = tle_[robot];
  if (r.window.empty()) r.window.assign(params_.tle_window, 0.0);
  if (!std::isfinite(tle)) return;  // counted by the controller; keeps the means finite
  if (r.samples == 0) {
    r.min = r.max = tle;
  } else {
    r.min = std::min(r.min, tle);
    r.max = std::max(r.max, tle);
  }
  ++r.samples;
  r.last = tle;
  r.sum += tle;
  r.controller_mean = controller_mean;
  r.xi_norm2_last = xi_norm2;
  // Ring buffer: subtract the sample that leaves the window.
  if (r.window_filled == r.window.size()) {
    r.window_sum -= r.window[r.window_next];
  } else {
    ++r.window_filled;
  }
  r.window[r.window_next] = tle;
  r.window_sum += tle;
  r.window_next = (r.window_next + 1) % r.window.size();
  r.bin_sum += tle;
  ++r.bin_samples;
}

void MetricsCollector::Add(const ReceivedMessage& m) {
  if (finished_) throw std::logic_error("metrics: Add() after Finish()");
  if (messages_ == 0) t0_ns_ = m.log_time_ns;
  ++messages_;
  last_ns_ = std::max(last_ns_, m.log_time_ns);

  // Time bins: close every bin that ended before this message.
  const std::uint64_t since = m.log_time_ns > t0_ns_ ? m.log_time_ns - t0_ns_ : 0;
  const auto bin = static_cast<std::uint64_t>(static_cast<double>(since) * 1e-9 / params_.bin_s);
  if (bin > bin_index_) {
    CloseBin();
    bin_index_ = bin;  // empty bins in between write no rows
  }

  auto it = topics_.find(m.topic);
  if (it == topics_.end()) {
    it = topics_.emplace(std::string(m.topic), TopicStats{}).first;
    it->second.type = m.type;
    it->second.first_log_time_ns = m.log_time_ns;
  }
  TopicStats& topic = it->second;
  ++topic.count;
  ++topic.bin_count;
  topic.bytes += m.payload.size();
  topic.last_log_time_ns = std::max(topic.last_log_time_ns, m.log_time_ns);
  if (m.publish_time_ns != 0) {
    // Difference in integers first: ns since the epoch do not fit a double.
    const double latency =
        static_cast<double>(static_cast<std::int64_t>(m.log_time_ns - m.publish_time_ns)) * 1e-9;
    topic.latency_sum_s += latency;
    topic.latency_max_s = topic.latency_samples ? std::max(topic.latency_max_s, latency) : latency;
    ++topic.latency_samples;
    if (latency > params_.late_threshold_s) ++topic.late;
  }
  if (m.writer_sequence != 0) {
    auto [last, first] = topic.last_sequence.try_emplace(m.writer_id, m.writer_sequence);
    std::uint64_t& missing = topic.missing[m.writer_id];
    // Writers number their samples from 1: a later first one means we missed the start.
    if (first) {
      topic.sequence_gaps += m.writer_sequence - 1;
      missing = m.writer_sequence - 1;
    } else if (m.writer_sequence > last->second) {
      topic.sequence_gaps += m.writer_sequence - last->second - 1;
      missing += m.writer_sequence - last->second - 1;
      last->second = m.writer_sequence;
    } else if (m.writer_sequence < last->second && missing > 0) {
      // Out of order: it fills a gap (a repeated one would be counted off too;
      // DDS delivers a reliable writer's sample once).
      --topic.sequence_gaps;
      --missing;
    }
  }
  if (!m.valid) {
    ++topic.bad_payload;
    return;
  }

  Decoders& d = *decoders_;
  if (m.type == "direx.SensorSample") {
    if (!ParseInto(&d.sensor, m.payload)) {
      ++topic.bad_payload;
      return;
    }
    for (const double v : d.sensor.values()) {
      if (!std::isfinite(v)) {
        ++topic.nonfinite;
        return;
      }
    }
    TrackTick(topic, d.sensor.robot_id(), m.writer_id, d.sensor.tick());
  } else if (m.type == "direx.MotorCommand") {
    if (!ParseInto(&d.motor, m.payload)) {
      ++topic.bad_payload;
      return;
    }
    TrackTick(topic, d.motor.robot_id(), m.writer_id, d.motor.tick());
  } else if (m.type == "direx.ControllerState") {
    if (!ParseInto(&d.state, m.payload)) {
      ++topic.bad_payload;
      return;
    }
    TrackTick(topic, d.state.robot_id(), m.writer_id, d.state.tick());
    AddTle(d.state.robot_id(), d.state.tle(), d.state.tle_mean(), d.state.xi_norm2());
  } else if (m.type == "direx.Metric") {
    if (!ParseInto(&d.metric, m.payload)) {
      ++topic.bad_payload;
      return;
    }
    if (d.metric.name() == "nrmse") {
      const auto label = d.metric.labels().find("primitive");
      const std::string primitive = label == d.metric.labels().end() ? "" : label->second;
      nrmse_[d.metric.robot_id()][primitive] = d.metric.value();
      bin_nrmse_[d.metric.robot_id()][primitive] = d.metric.value();
    }
  }
}

void MetricsCollector::CloseBin() {
  if (csv_ == nullptr || messages_ == 0) {
    for (auto& [name, t] : topics_) t.bin_count = 0;
    for (auto& [robot, r] : tle_) {
      r.bin_sum = 0;
      r.bin_samples = 0;
    }
    bin_nrmse_.clear();
    return;
  }
  std::ostream& out = *csv_;
  const double time_s = static_cast<double>(bin_index_ + 1) * params_.bin_s;
  auto row = [&](const std::string& robot, const char* metric, const std::string& label,
                 double value) {
    out << time_s << ',' << robot << ',' << metric << ',' << label << ',' << value << '\n';
  };
  for (auto& [name, t] : topics_) {
    row("", "rate_hz", name, static_cast<double>(t.bin_count) / params_.bin_s);
    row("", "dropped", name, static_cast<double>(t.dropped));
    row("", "sequence_gaps", name, static_cast<double>(t.sequence_gaps));
    row("", "late", name, static_cast<double>(t.late));
    row("", "bad_payload", name, static_cast<double>(t.bad_payload));
    t.bin_count = 0;
  }
  for (auto& [robot, r] : tle_) {
    if (r.bin_samples == 0) continue;
    const std::string id = std::to_string(robot);
    row(id, "tle", "", r.bin_sum / static_cast<double>(r.bin_samples));
    row(id, "tle_running_mean", "", r.running_mean());
    row(id, "tle_controller_mean", "", r.controller_mean);
    row(id, "xi_norm2", "", r.xi_norm2_last);
    r.bin_sum = 0;
    r.bin_samples = 0;
  }
  for (const auto& [robot, primitives] : bin_nrmse_) {
    for (const auto& [primitive, value] : primitives)
      row(std::to_string(robot), "nrmse", primitive, value);
  }
  bin_nrmse_.clear();
  out.flush();
}

void MetricsCollector::Finish() {
  if (finished_) return;
  CloseBin();
  finished_ = true;
}

nlohmann::json MetricsCollector::Summary() const {
  using nlohmann::json;
  json s;
  s["messages"] = messages_;
  s["duration_s"] = duration_s();
  s["params"] = {{"tle_window", params_.tle_window},
                 {"late_threshold_s", params_.late_threshold_s},
                 {"bin_s", params_.bin_s}};
  json topics = json::object();
  for (const auto& [name, t] : topics_) {
    const double span = static_cast<double>(t.last_log_time_ns - t.first_log_time_ns) * 1e-9;
    topics[name] = {
        {"type", t.type},
        {"count", t.count},
        {"bytes", t.bytes},
        // Rate over the topic's own span: (n - 1) intervals.
        {"rate_hz", span > 0 ? static_cast<double>(t.count - 1) / span : 0.0},
        {"bad_payload", t.bad_payload},
        {"late", t.late},
        {"dropped", t.dropped},
        {"sequence_gaps", t.sequence_gaps},
        {"duplicate_or_old", t.duplicate_or_old},
        {"restarts", t.restarts},
        {"other_writer_samples", t.other_writer_samples},
        {"nonfinite", t.nonfinite},
        {"latency_mean_ms",
         t.latency_samples ? 1e3 * t.latency_sum_s / static_cast<double>(t.latency_samples) : 0.0},
        {"latency_max_ms", 1e3 * t.latency_max_s},
    };
  }
  s["topics"] = topics;
  json robots = json::object();
  for (const auto& [robot, r] : tle_) {
    robots[std::to_string(robot)] = {{"tle_samples", r.samples},
                                     {"tle_last", r.last},
                                     {"tle_mean", r.mean()},
                                     {"tle_min", r.min},
                                     {"tle_max", r.max},
                                     {"tle_running_mean", r.running_mean()},
                                     {"tle_controller_mean", r.controller_mean}};
  }
  s["robots"] = robots;
  json nrmse = json::object();
  for (const auto& [robot, primitives] : nrmse_) {
    json p = json::object();
    for (const auto& [primitive, value] : primitives) p[primitive] = value;
    nrmse[std::to_string(robot)] = p;
  }
  s["nrmse"] = nrmse;
  return s;
}

}  // namespace direx::monitor
