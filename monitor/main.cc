// direx-monitor: records every topic to MCAP with metrics, inspects topics,
// replays recordings and writes run reports.
//
//   direx-monitor record [--run-dir DIR] [--topics T ...] [--duration S]
//   direx-monitor topic list [--wait S] [--json]
//   direx-monitor topic echo TOPIC [--count N]
//   direx-monitor topic hz TOPIC [--window S] [--count N] [--json]
//   direx-monitor replay FILE [--rate R | --fast] [--topics T ...]
//   direx-monitor report RUN_DIR
//   direx-monitor bridge [--port P] [--address A] [--replay FILE [--rate R]]
//
// Every subcommand but `report` is a direx service (--spec, --set, --domain,
// --describe, SIGINT/SIGTERM; services/runtime/service.h).
#include <sys/resource.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "direx/idl/schema.pb.h"
#include "monitor/bridge.h"
#include "monitor/bridge_server.h"
#include "monitor/primitives_report.h"
#include "monitor/proto_schema.h"
#include "monitor/recorder.h"
#include "monitor/replay.h"
#include "monitor/report.h"
#include "monitor/run_summary.h"
#include "monitor/segments.h"
#include "services/runtime/core_topics.h"
#include "services/runtime/describe.h"
#include "services/runtime/service.h"

namespace {

namespace fs = std::filesystem;
using direx::ServiceContext;
using nlohmann::json;
using std::chrono::milliseconds;

constexpr const char* kUsage =
    "direx-monitor: recorder, topic tools, replay and reports of direx runs\n"
    "\n"
    "  direx-monitor record [--run-dir DIR] [--topics T ...] [--duration S]\n"
    "      record every topic to DIR/recording.mcap, with DIR/metrics.csv and summary.json\n"
    "  direx-monitor topic list [--wait S] [--json]\n"
    "      topics, types, publishers and subscribers seen through DDS discovery\n"
    "  direx-monitor topic echo TOPIC [--count N]\n"
    "      print each message as one line of JSON, decoded through the schema topic\n"
    "  direx-monitor topic hz TOPIC [--window S] [--count N] [--json]\n"
    "      message rate of a topic\n"
    "  direx-monitor replay FILE [--rate R | --fast] [--topics T ...]\n"
    "      republish a recording at its original timing (or as fast as possible)\n"
    "  direx-monitor report RUN_DIR\n"
    "      write RUN_DIR/report.md with PNG plots (gnuplot)\n"
    "  direx-monitor bridge [--port P] [--address A] [--replay FILE [--rate R]]\n"
    "      live view: Foxglove WebSocket server and web page for a run or a recording\n"
    "\n"
    "Run 'direx-monitor SUBCOMMAND --help' for the options of each.\n";

std::string HostName() {
  char buffer[256] = {0};
  gethostname(buffer, sizeof(buffer) - 1);
  return buffer;
}

std::string DefaultRunDir(const direx::ExperimentSpec& spec) {
  if (!spec.run_dir().empty()) return spec.run_dir();
  const std::time_t now = std::time(nullptr);
  char stamp[32];
  std::strftime(stamp, sizeof(stamp), "%Y%m%d-%H%M%S", std::gmtime(&now));
  return "runs/" + spec.name() + "-" + stamp;
}

// Waits until a writer of `topic` is discovered; returns it, or nothing when
// the timeout passes or a stop is requested.
std::optional<direx::DiscoveredEndpoint> WaitForWriter(ServiceContext& ctx,
                                                       const std::string& topic, double timeout_s) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  do {
    for (const auto& e : ctx.bus().discovered_endpoints()) {
      if (e.is_writer && e.topic == topic) return e;
    }
  } while (std::chrono::steady_clock::now() < deadline && !ctx.wait_for_stop(milliseconds(50)));
  return std::nullopt;
}

direx::TopicSpec SpecOf(const direx::DiscoveredEndpoint& e) {
  direx::TopicSpec spec;
  spec.name = e.topic;
  spec.type = e.type;
  spec.qos = e.transient_local ? direx::Qos::kLatched : direx::Qos::kStream;
  spec.keyed = e.keyed;
  spec.exclusive_ownership = e.exclusive_ownership;
  return spec;
}

// ---------------------------------------------------------------- record

int Record(int argc, char** argv) {
  direx::Service service(
      "direx-monitor record",
      "Records every direx topic of a run to MCAP, with metrics.csv and summary.json.");
  service.observe_all_topics();
  std::string run_dir, out;
  std::vector<std::string> topics;
  double flush_period_s = 0, duration_s = 0, late_threshold_s = 0.1;
  std::size_t tle_window = 1000;
  bool progress = false;
  auto& cli = service.cli();
  cli.add_option("--run-dir", run_dir,
                 "Run folder (default: spec run_dir, else runs/<name>-<UTC time>)");
  cli.add_option("--out", out, "Recording file (default: RUN_DIR/recording.mcap)");
  cli.add_option("--topics", topics,
                 "Only these topics (default: spec monitor.topics, else every topic)");
  cli.add_option("--flush-period", flush_period_s,
                 "Seconds between flushes (default: spec monitor.flush_period_s)");
  cli.add_option("--duration", duration_s,
                 "Stop after this many wall-clock seconds (0: until stopped)");
  cli.add_option("--tle-window", tle_window, "Running-mean window of the TLE, in samples");
  cli.add_option("--late-threshold", late_threshold_s,
                 "A message later than this (s) counts as late");
  cli.add_flag("--progress", progress, "Print a JSON line on stdout after every flush");
  service.set_component(direx::monitor::RecorderKind().name, false);
  service.declare_for_spec(direx::monitor::RecorderTopics);
  return service.run(argc, argv, [&](ServiceContext& ctx) {
    const auto& monitor = ctx.spec().monitor();
    if (run_dir.empty()) run_dir = DefaultRunDir(ctx.spec());
    fs::create_directories(run_dir);
    direx::monitor::RecorderOptions o;
    // A restarted recorder goes on in the next segment (monitor/segments.h).
    const direx::monitor::SegmentFiles files = direx::monitor::next_segment_files(run_dir);
    o.recording_path = out.empty() ? files.recording : out;
    o.metrics_path = files.metrics;
    o.summary_path = files.summary;
    o.rejected_path = files.rejected;
    o.flush_period_s = flush_period_s > 0
                           ? flush_period_s
                           : (monitor.flush_period_s() > 0 ? monitor.flush_period_s() : 1.0);
    o.topics = !topics.empty()
                   ? topics
                   : std::vector<std::string>(monitor.topics().begin(), monitor.topics().end());
    o.metrics.tle_window = tle_window;
    o.metrics.late_threshold_s = late_threshold_s;
    direx::monitor::Recorder recorder(ctx.bus(), o);
    ctx.log().info("recording to {}", o.recording_path);
    ctx.set_state(direx::Health::READY);
    const auto start = std::chrono::steady_clock::now();
    std::uint64_t flushes = 0;
    while (!ctx.wait_for_stop(milliseconds(20)) && recorder.failure().empty()) {
      const auto stats = recorder.stats();
      ctx.counters()["recorded"] = stats.written;
      ctx.counters()["rejected_samples"] = stats.rejected;
      if (progress && stats.flushes != flushes) {
        flushes = stats.flushes;
        std::cout << json{{"flushes", stats.flushes},
                          {"flushed_messages", stats.written_at_last_flush},
                          {"bytes", stats.bytes},
                          {"topics", stats.topics}}
                         .dump()
                  << std::endl;
      }
      if (duration_s > 0 &&
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >=
              duration_s) {
        break;
      }
    }
    recorder.Stop();
    const auto stats = recorder.stats();
    ctx.counters()["recorded"] = stats.written;
    ctx.counters()["rejected_samples"] = stats.rejected;
    std::cout << json{{"recording", o.recording_path}, {"received", stats.received},
                      {"written", stats.written},      {"invalid", stats.invalid},
                      {"rejected", stats.rejected},    {"unwritten", stats.unwritten},
                      {"bytes", stats.bytes},          {"topics", recorder.subscribed_topics()}}
                     .dump()
              << std::endl;
    // A full disk: the recording ends at its last complete record and the
    // summary says so; the run learns of it from the exit status.
    if (!recorder.failure().empty()) {
      ctx.log().error(
          "recording stopped: {} ({} messages not written; {} is readable up to "
          "its last complete record)",
          recorder.failure(), stats.unwritten, o.recording_path);
      return 1;
    }
    return 0;
  });
}

// ---------------------------------------------------------------- topic list

int TopicList(int argc, char** argv) {
  direx::Service service(
      "direx-monitor topic list",
      "Lists topics, types, publishers and subscribers seen through DDS discovery.");
  service.observe_all_topics();
  double wait_s = 2;
  bool as_json = false;
  service.cli().add_option("--wait", wait_s, "Seconds of discovery before listing");
  service.cli().add_flag("--json", as_json, "Print JSON instead of a table");
  return service.run(argc, argv, [&](ServiceContext& ctx) {
    const std::string self = ctx.name() + "@" + HostName() + ":" + std::to_string(getpid());
    ctx.wait_for_stop(milliseconds(static_cast<int64_t>(wait_s * 1e3)));
    struct Row {
      std::set<std::string> types, publishers, subscribers;
      std::size_t writers = 0, readers = 0;
    };
    std::map<std::string, Row> rows;
    for (const auto& e : ctx.bus().discovered_endpoints()) {
      // This tool's own health and schema endpoints: local ones carry no name.
      if (e.participant_name == self || e.participant_name.empty()) continue;
      Row& r = rows[e.topic];
      r.types.insert(e.type);
      (e.is_writer ? r.publishers : r.subscribers).insert(e.participant_name);
      ++(e.is_writer ? r.writers : r.readers);
    }
    if (as_json) {
      json out = json::array();
      for (const auto& [topic, r] : rows) {
        out.push_back({{"topic", topic},
                       {"types", r.types},
                       {"writers", r.writers},
                       {"readers", r.readers},
                       {"publishers", r.publishers},
                       {"subscribers", r.subscribers}});
      }
      std::cout << out.dump(2) << std::endl;
      return 0;
    }
    auto join = [](const std::set<std::string>& s) {
      std::string out;
      for (const auto& x : s) out += (out.empty() ? "" : ", ") + x;
      return out.empty() ? std::string("-") : out;
    };
    std::cout << "topic\ttype\twriters\treaders\tpublishers\tsubscribers\n";
    for (const auto& [topic, r] : rows) {
      std::cout << topic << '\t' << join(r.types) << '\t' << r.writers << '\t' << r.readers << '\t'
                << join(r.publishers) << '\t' << join(r.subscribers) << '\n';
    }
    std::cout.flush();
    return 0;
  });
}

// ---------------------------------------------------------------- topic echo

int TopicEcho(int argc, char** argv) {
  direx::Service service(
      "direx-monitor topic echo",
      "Prints each message of a topic as one line of JSON, decoded through the schema "
      "topic (no generated code needed). Bad payloads are reported on stderr.");
  service.observe_all_topics();
  std::string topic;
  std::uint64_t count = 0;
  double wait_s = 10, schema_wait_s = 2;
  service.cli().add_option("topic", topic, "Topic to print")->required();
  service.cli().add_option("--count", count,
                           "Exit after this many samples, good or bad (0: until stopped)");
  service.cli().add_option("--wait", wait_s, "Seconds to wait for a writer of the topic");
  service.cli().add_option("--schema-wait", schema_wait_s,
                           "Seconds to wait for the type's schema announcement");
  return service.run(argc, argv, [&](ServiceContext& ctx) {
    std::mutex mutex;
    direx::monitor::DynamicDecoder decoder;
    std::set<std::string> announced;  // types with a received schema
    direx::TopicSpec schema_topic;
    schema_topic.name = "schema";
    schema_topic.type = direx::SchemaAnnouncement::descriptor()->full_name();
    schema_topic.qos = direx::Qos::kLatched;
    auto schema_reader = ctx.bus().create_reader(schema_topic, [&](const direx::RawSample& s) {
      direx::SchemaAnnouncement a;
      if (!s.valid || !a.ParseFromArray(s.payload.data(), static_cast<int>(s.payload.size())))
        return;
      std::lock_guard<std::mutex> lock(mutex);
      try {
        decoder.AddFileDescriptorSet(a.files().SerializeAsString());
        for (const auto& t : a.topics()) announced.insert(t.type());
      } catch (const std::invalid_argument& e) {
        ctx.log().warn("schema announcement of '{}' is unusable: {}", a.service(), e.what());
      }
    });
    const auto writer = WaitForWriter(ctx, topic, wait_s);
    if (!writer) {
      ctx.log().error("no writer of topic '{}' within {} s", topic, wait_s);
      return 1;
    }
    const std::string type = writer->type;
    // The schema topic is latched: the writer's announcement comes shortly.
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(schema_wait_s);
    while (std::chrono::steady_clock::now() < deadline && !ctx.stop_requested()) {
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (announced.count(type) && decoder.Find(type) != nullptr) break;
      }
      ctx.wait_for_stop(milliseconds(20));
    }
    {
      std::lock_guard<std::mutex> lock(mutex);
      if (decoder.Find(type) == nullptr) {
        const auto* d =
            google::protobuf::DescriptorPool::generated_pool()->FindMessageTypeByName(type);
        if (d == nullptr) {
          ctx.log().error("no schema for type '{}' of topic '{}': no announcement on 'schema'",
                          type, topic);
          return 1;
        }
        ctx.log().warn("no schema announcement for '{}': decoding with the descriptors built in",
                       type);
        decoder.AddFileDescriptorSet(direx::monitor::FileDescriptorSetFor(d));
      }
    }
    std::uint64_t seen = 0, bad = 0;
    auto reader = ctx.bus().create_reader(SpecOf(*writer), [&](const direx::RawSample& s) {
      std::lock_guard<std::mutex> lock(mutex);
      if (count > 0 && seen >= count) return;
      ++seen;
      if (!s.valid) {
        ++bad;
        std::cerr << "bad payload on '" << topic << "': not a direx envelope ("
                  << direx::monitor::DescribeBytes(s.payload) << ")" << std::endl;
      } else {
        const auto r = decoder.ToJson(type, s.payload);
        if (r.ok) {
          std::cout << r.json << '\n';
        } else {
          ++bad;
          std::cerr << "bad payload on '" << topic << "': " << r.error << std::endl;
        }
      }
      std::cout.flush();
      if (count > 0 && seen >= count) ctx.request_stop();
    });
    ctx.set_state(direx::Health::READY);
    ctx.wait_for_stop();
    reader.reset();
    schema_reader.reset();
    ctx.log().info("{} samples, {} bad", seen, bad);
    return 0;
  });
}

// ---------------------------------------------------------------- topic hz

int TopicHz(int argc, char** argv) {
  direx::Service service("direx-monitor topic hz", "Prints the message rate of a topic.");
  service.observe_all_topics();
  std::string topic;
  double window_s = 1, wait_s = 10;
  std::uint64_t reports = 0;
  bool as_json = false;
  service.cli().add_option("topic", topic, "Topic to measure")->required();
  service.cli().add_option("--window", window_s, "Seconds per report");
  service.cli().add_option("--count", reports, "Exit after this many reports (0: until stopped)");
  service.cli().add_option("--wait", wait_s, "Seconds to wait for a writer of the topic");
  service.cli().add_flag("--json", as_json, "One JSON object per report");
  return service.run(argc, argv, [&](ServiceContext& ctx) {
    const auto writer = WaitForWriter(ctx, topic, wait_s);
    if (!writer) {
      ctx.log().error("no writer of topic '{}' within {} s", topic, wait_s);
      return 1;
    }
    std::mutex mutex;
    std::vector<double> arrivals;  // steady seconds, this window
    arrivals.reserve(1 << 16);
    std::uint64_t total = 0, invalid = 0;
    const auto t0 = std::chrono::steady_clock::now();
    auto reader = ctx.bus().create_reader(SpecOf(*writer), [&](const direx::RawSample& s) {
      const double t = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      std::lock_guard<std::mutex> lock(mutex);
      arrivals.push_back(t);
      ++total;
      invalid += s.valid ? 0 : 1;
    });
    ctx.set_state(direx::Health::READY);
    std::uint64_t done = 0;
    double previous_last = -1;
    while (!ctx.wait_for_stop(milliseconds(static_cast<int64_t>(window_s * 1e3)))) {
      std::vector<double> a;
      std::uint64_t n_total, n_invalid;
      {
        std::lock_guard<std::mutex> lock(mutex);
        a.swap(arrivals);
        arrivals.reserve(a.capacity());
        n_total = total;
        n_invalid = invalid;
      }
      double min = 0, max = 0, mean = 0, var = 0;
      std::vector<double> gaps;
      for (std::size_t i = 0; i < a.size(); ++i) {
        const double prev = i > 0 ? a[i - 1] : previous_last;
        if (prev >= 0) gaps.push_back(a[i] - prev);
      }
      if (!a.empty()) previous_last = a.back();
      if (!gaps.empty()) {
        min = *std::min_element(gaps.begin(), gaps.end());
        max = *std::max_element(gaps.begin(), gaps.end());
        for (double g : gaps) mean += g;
        mean /= static_cast<double>(gaps.size());
        for (double g : gaps) var += (g - mean) * (g - mean);
        var /= static_cast<double>(gaps.size());
      }
      const double rate = static_cast<double>(a.size()) / window_s;
      if (as_json) {
        std::cout << json{{"topic", topic},       {"rate_hz", rate},
                          {"count", a.size()},    {"total", n_total},
                          {"invalid", n_invalid}, {"min_ms", 1e3 * min},
                          {"max_ms", 1e3 * max},  {"std_ms", 1e3 * std::sqrt(var)}}
                         .dump()
                  << std::endl;
      } else {
        std::cout << topic << ": " << rate << " Hz (n=" << a.size() << ", min " << 1e3 * min
                  << " ms, max " << 1e3 * max << " ms, std " << 1e3 * std::sqrt(var) << " ms)"
                  << std::endl;
      }
      if (reports > 0 && ++done >= reports) break;
    }
    reader.reset();
    return 0;
  });
}

// ---------------------------------------------------------------- replay

int ReplayCommand(int argc, char** argv) {
  direx::Service service(
      "direx-monitor replay",
      "Republishes a recording's topics at the original timing or as fast as possible.");
  std::string file;
  direx::monitor::ReplayOptions o;
  bool include_health = false;
  service.cli().add_option("file", file, "Recording (.mcap)")->required()->check(CLI::ExistingFile);
  service.cli().add_option("--rate", o.rate, "Speed factor: 2 = twice as fast as recorded");
  service.cli().add_flag("--fast", o.as_fast_as_possible,
                         "As fast as possible, ignoring the timing");
  service.cli().add_option("--topics", o.topics, "Only these topics (default: all but health)");
  service.cli().add_flag("--include-health", include_health,
                         "Also replay the recorded health heartbeats");
  service.cli().add_option("--wait-readers", o.min_readers,
                           "Before each topic, wait for this many readers");
  service.cli().add_option("--reader-timeout", o.wait_for_readers_s,
                           "Seconds to wait for readers per topic");
  return service.run(argc, argv, [&](ServiceContext& ctx) {
    if (include_health) o.exclude.clear();
    ctx.set_state(direx::Health::READY);
    const auto stats =
        direx::monitor::Replay(ctx.bus(), file, o, [&] { return ctx.stop_requested(); });
    std::cout << json{{"published", stats.published},   {"failed", stats.failed},
                      {"skipped", stats.skipped},       {"wall_s", stats.wall_s},
                      {"recorded_s", stats.recorded_s}, {"truncated", stats.truncated}}
                     .dump()
              << std::endl;
    return stats.failed == 0 ? 0 : 1;
  });
}

// ---------------------------------------------------------------- report

int Report(int argc, char** argv) {
  CLI::App app(
      "Writes RUN_DIR/report.md with PNG plots (gnuplot) from recording.mcap or metrics.csv, "
      "and (with recording.mcap and spec.pbtxt) timeline_<robot>.csv and run_summary.json.",
      "direx-monitor report");
  std::string run_dir;
  direx::monitor::ReportOptions o;
  app.add_option("run_dir", run_dir, "Run folder")->required()->check(CLI::ExistingDirectory);
  app.add_option("--gnuplot", o.gnuplot, "gnuplot executable");
  app.add_option("--tle-window", o.metrics.tle_window,
                 "Running-mean window of the TLE, in samples");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  try {
    const auto r = direx::monitor::WriteReport(run_dir, o);
    json out{{"report", r.report_path},
             {"plots", r.plots},
             {"source", r.source},
             {"messages", r.messages},
             {"recording_truncated", r.recording_truncated}};
    // The behaviour summary needs the recording and the run's spec.
    if (fs::exists(fs::path(run_dir) / "recording.mcap") &&
        fs::exists(fs::path(run_dir) / "spec.pbtxt")) {
      out["behaviour"] = direx::monitor::summarize_run_dir(run_dir)["robots"];
      direx::monitor::PrimitivesReportOptions po;
      po.gnuplot = o.gnuplot;
      const json primitives = direx::monitor::summarize_primitives(run_dir, po);
      if (!primitives.empty()) out["primitives"] = primitives;
    }
    std::cout << out.dump() << std::endl;
    return 0;
  } catch (const std::exception& e) {
    std::cerr << "direx-monitor report: error: " << e.what() << std::endl;
    return std::string(e.what()).find("neither") != std::string::npos ? 2 : 1;
  }
}

// ---------------------------------------------------------------- bridge

// The live view page bundled by the build beside this binary
// (<bin>/../share/direx/liveview), or empty.
std::string BundledPage() {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (ec) return "";
  const fs::path dir = exe.parent_path().parent_path() / "share" / "direx" / "liveview";
  return fs::is_directory(dir) ? dir.string() : "";
}

// Lowers the scheduling priority of every thread of this process (Linux
// keeps a nice value per thread; threads started later inherit the caller's).
// Returns the threads it could not change.
int NiceEveryThread(int nice) {
  int failed = 0;
  std::error_code ec;
  for (const auto& task : fs::directory_iterator("/proc/self/task", ec)) {
    const int tid = std::atoi(task.path().filename().c_str());
    if (tid > 0 && setpriority(PRIO_PROCESS, static_cast<id_t>(tid), nice) != 0) ++failed;
  }
  return ec ? -1 : failed;
}

int BridgeCommand(int argc, char** argv) {
  direx::Service service(
      "direx-monitor bridge",
      "Live view: serves the Foxglove WebSocket protocol (foxglove.websocket.v1) and the live "
      "view page on one port, for the run on this domain and partition, or for a recording.");
  service.observe_all_topics();
  direx::monitor::BridgeServerOptions server_options;
  direx::monitor::BridgeOptions bridge_options;
  direx::monitor::BridgeReplayOptions replay_options;
  std::string replay, static_dir;
  double duration_s = 0;
  auto& cli = service.cli();
  cli.add_option("--address", server_options.address,
                 "Address to bind (default 127.0.0.1: this machine only)");
  cli.add_option("--port", server_options.port, "TCP port (0: any free port, printed on stdout)");
  cli.add_option("--static-dir", static_dir,
                 "Folder of the page (default: the page bundled with this build)");
  cli.add_option("--queue", server_options.client_queue_messages,
                 "Messages a client may have waiting before the oldest is dropped");
  cli.add_option("--topics", bridge_options.topics, "Only these topics (default: every topic)");
  // A real-time run (100 Hz control) is seen in full; a lock-step run faster
  // than real time is decimated, so a viewer costs it little
  // (docs/BENCHMARKS.md "Live view cost").
  server_options.max_rate_hz = 200;
  cli.add_option("--max-rate", server_options.max_rate_hz,
                 "Per client: at most this many messages per second of each topic and robot, "
                 "in bursts of a second's worth; the run's writers send the bridge no more "
                 "of each stream (0: every message)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  server_options.flush_interval_ms = 20;
  cli.add_option("--flush-ms", server_options.flush_interval_ms,
                 "Per client: send what arrived within this many ms in one write (0: at once)")
      ->capture_default_str()
      ->check(CLI::Range(0, 1000));
  cli.add_option("--replay", replay, "Serve this recording (.mcap) instead of the live run")
      ->check(CLI::ExistingFile);
  cli.add_option("--rate", replay_options.rate, "Replay speed factor: 2 = twice as fast");
  cli.add_flag("--wait-subscriber", replay_options.wait_for_subscriber,
               "Report READY (a run starts its services in order) or start the replay only "
               "once a client subscribes");
  std::string port_file;
  cli.add_option("--port-file", port_file, "Write the bound port to this file");
  // A viewer takes what the run leaves: at nice 10 the scheduler does not
  // preempt the run's lock-step chain for the bridge's bus threads
  // (docs/BENCHMARKS.md "Live view cost").
  int nice = 10;
  cli.add_option("--nice", nice, "Scheduling niceness of the bridge's threads (0: unchanged)")
      ->capture_default_str()
      ->check(CLI::Range(0, 19));
  // In a run's services: the start barrier waits until its readers matched,
  // the ones the recorder has (the same table, the same filter).
  service.declare_for_spec([](const direx::ExperimentSpec& spec) {
    return direx::monitor::ObserverTopics(
        {spec.monitor().topics().begin(), spec.monitor().topics().end()},
        "streamed to the live view");
  });
  cli.add_option("--duration", duration_s, "Stop after this many seconds (0: until stopped)");
  return service.run(argc, argv, [&](ServiceContext& ctx) {
    if (nice > 0 && NiceEveryThread(nice) != 0) {
      ctx.log().warn("could not set niceness {} on every thread", nice);
    }
    // What no client gets, the run's writers need not send the bridge either.
    bridge_options.max_rate_hz = server_options.max_rate_hz;
    server_options.static_dir = static_dir.empty() ? BundledPage() : static_dir;
    server_options.metadata["partition"] = ctx.spec().partition();
    server_options.metadata["domain_id"] = std::to_string(ctx.spec().domain_id());
    server_options.metadata["source"] = replay.empty() ? "live" : "replay";
    std::unique_ptr<direx::monitor::BridgeServer> server;
    try {
      server = std::make_unique<direx::monitor::BridgeServer>(server_options);
    } catch (const std::runtime_error& e) {
      ctx.log().error("{}", e.what());
      return 1;
    }
    if (server_options.static_dir.empty()) {
      ctx.log().warn("no live view page: it is not built (monitor/web/install.sh, then build)");
    }
    std::unique_ptr<direx::monitor::Bridge> bridge;
    if (replay.empty()) {
      bridge = std::make_unique<direx::monitor::Bridge>(ctx.bus(), *server, bridge_options);
    }
    const std::string host = server_options.address.find(':') != std::string::npos
                                 ? "[" + server_options.address + "]"
                                 : server_options.address;
    const std::string where = host + ":" + std::to_string(server->port());
    std::cout << json{{"page", "http://" + where + "/"},
                      {"websocket", "ws://" + where},
                      {"port", server->port()}}
                     .dump()
              << std::endl;
    ctx.log().info("live view on http://{}/ (Foxglove: ws://{})", where, where);
    if (!port_file.empty()) {
      const std::string tmp = port_file + ".tmp";
      std::ofstream(tmp) << server->port() << "\n";
      fs::rename(tmp, port_file);  // whole or not at all
    }
    if (replay.empty() && replay_options.wait_for_subscriber) {
      ctx.log().info("waiting for a client to subscribe");
      while (server->subscriptions() == 0 && !ctx.wait_for_stop(milliseconds(10))) {
      }
    }
    ctx.set_state(direx::Health::READY);
    const auto start = std::chrono::steady_clock::now();
    const auto expired = [&] {
      return duration_s > 0 &&
             std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >=
                 duration_s;
    };
    const auto count = [&] {
      const auto s = server->stats();
      ctx.counters()["clients"] = s.clients;
      ctx.counters()["sent"] = s.sent;
      ctx.counters()["dropped"] = s.dropped;
      ctx.counters()["decimated"] = s.decimated;
      if (bridge) {
        const auto b = bridge->stats();
        ctx.counters()["received"] = b.received;
        ctx.counters()["forwarded"] = b.forwarded;
        ctx.counters()["refused"] = b.refused;
        ctx.counters()["parameter_requests"] = b.parameter_requests;
        ctx.counters()["parameter_timeouts"] = b.parameter_timeouts;
      }
    };
    if (!replay.empty()) {
      std::thread counting([&] {
        while (!ctx.wait_for_stop(milliseconds(200))) count();
      });
      direx::monitor::BridgeReplayStats r;
      try {
        r = direx::monitor::ReplayToBridge(*server, replay, replay_options,
                                           [&] { return ctx.stop_requested() || expired(); });
      } catch (const std::exception& e) {
        ctx.log().error("{}", e.what());
        ctx.request_stop();
        counting.join();
        return 1;
      }
      std::cout << json{{"replayed", r.published},
                        {"channels", r.channels},
                        {"wall_s", r.wall_s},
                        {"recorded_s", r.recorded_s},
                        {"truncated", r.truncated}}
                       .dump()
                << std::endl;
      // The viewer keeps the last state on screen until stopped.
      while (!expired() && !ctx.wait_for_stop(milliseconds(50))) {
      }
      ctx.request_stop();
      counting.join();
    } else {
      while (!expired() && !ctx.wait_for_stop(milliseconds(200))) count();
    }
    count();
    bridge.reset();
    const auto s = server->stats();
    server.reset();
    std::cout << json{{"sent", s.sent},
                      {"dropped", s.dropped},
                      {"decimated", s.decimated},
                      {"published", s.published}}
                     .dump()
              << std::endl;
    return 0;
  });
}

}  // namespace

int main(int argc, char** argv) {
  const std::string command = argc > 1 ? argv[1] : "";
  if (command == "record") return Record(argc - 1, argv + 1);
  if (command == "replay") return ReplayCommand(argc - 1, argv + 1);
  if (command == "report") return Report(argc - 1, argv + 1);
  if (command == "bridge") return BridgeCommand(argc - 1, argv + 1);
  if (command == "topic") {
    const std::string sub = argc > 2 ? argv[2] : "";
    if (sub == "list") return TopicList(argc - 2, argv + 2);
    if (sub == "echo") return TopicEcho(argc - 2, argv + 2);
    if (sub == "hz") return TopicHz(argc - 2, argv + 2);
    std::cerr << "direx-monitor topic: expected list, echo or hz"
              << (sub.empty() ? "" : ", not '" + sub + "'") << "\n\n"
              << kUsage;
    return 2;
  }
  if (command == "--help" || command == "-h") {
    std::cout << kUsage;
    return 0;
  }
  if (command == "--describe") {
    // What `record` does: it subscribes to every core topic (and to any other
    // topic once its schema is announced), as RecorderTopics declares.
    json topics = json::array();
    for (const auto& d : direx::monitor::ObserverTopics({}, "recorded by `direx-monitor record`")) {
      topics.push_back({{"topic", d.spec.name},
                        {"type", d.spec.type},
                        {"direction", "subscribe"},
                        {"qos", direx::to_string(d.spec.qos)},
                        {"keyed", d.spec.keyed},
                        {"exclusive_ownership", d.spec.exclusive_ownership},
                        {"rate_hz", 0},
                        {"description", d.description}});
    }
    std::cout << direx::describe_json("direx-monitor", topics) << std::endl;
    return 0;
  }
  if (command == "--version") {
    std::cout << DIREX_VERSION << std::endl;
    return 0;
  }
  std::cerr << (command.empty() ? std::string("direx-monitor: missing subcommand")
                                : "direx-monitor: unknown subcommand '" + command + "'")
            << "\n\n"
            << kUsage;
  return 2;
}
