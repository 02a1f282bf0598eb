// The recorder: follows discovery on a Bus, subscribes to every topic that
// has a writer (type-erased: raw protobuf bytes), and writes each sample to
// an MCAP file with its schema, log time (reception) and publish time
// (writer's source time). Metrics of the same stream go to metrics.csv and,
// on Stop(), summary.json.
//
// Schemas: a topic is subscribed once its message type is known, from the
// descriptors linked into this binary or from a SchemaAnnouncement on the
// latched `schema` topic (so foreign types record too).
//
// Threads: bus threads deliver samples into a queue; one recorder thread
// subscribes to newly discovered topics, writes the queued samples every
// 50 ms, and flushes the file every flush period, so after a kill -9 the file
// holds everything received up to the last flush.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "monitor/mcap_writer.h"
#include "monitor/metrics.h"
#include "monitor/proto_schema.h"
#include "services/runtime/bus.h"
#include "services/runtime/component.h"

namespace direx::monitor {

struct RecorderOptions {
  std::string recording_path;  // the .mcap file
  std::string metrics_path;    // metrics.csv; empty = no metrics
  std::string summary_path;    // summary.json written by Stop(); empty = none
  double flush_period_s = 1.0;
  std::vector<std::string> topics;  // empty = every topic
  MetricsParams metrics;
  std::size_t chunk_size = 1 << 20;
};

// Counters of a recorder, readable while it runs.
struct RecorderStats {
  std::uint64_t received = 0;  // samples delivered by the bus
  std::uint64_t written = 0;   // messages written to the file
  std::uint64_t invalid = 0;   // samples whose bytes were no direx envelope (recorded anyway)
  std::uint64_t flushes = 0;
  std::uint64_t written_at_last_flush = 0;  // in the file, readable after a kill -9
  std::uint64_t bytes = 0;                  // file size after the last flush
  std::size_t topics = 0;                   // subscribed topics
};

class Recorder {
 public:
  // Opens the files (throws std::runtime_error naming them) and starts
  // following discovery on `bus`, which must outlive the recorder.
  Recorder(Bus& bus, RecorderOptions options);
  // Stop()s if needed.
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // Unsubscribes, closes the MCAP file cleanly (summary + footer), finishes
  // the metrics and writes summary.json. Idempotent.
  void Stop();

  RecorderStats stats() const;
  // The topics subscribed so far.
  std::vector<std::string> subscribed_topics() const;
  // Blocks until `count` topics are subscribed or the timeout passes.
  bool WaitForTopics(std::size_t count, std::chrono::milliseconds timeout) const;
  // The metrics summary so far (as summary.json will hold it).
  nlohmann::json Summary() const;

 private:
  void OnEndpoint(const DiscoveredEndpoint& endpoint);
  void Loop();
  // Subscribes to pending topics whose schema is known; called on the loop thread.
  void SubscribePending();
  struct ChannelInfo {
    std::uint16_t id = 0;
    std::string topic;
    std::string type;
  };
  // Bus threads only queue samples; the loop thread writes them.
  void OnSample(const ChannelInfo* channel, const RawSample& sample);
  // Writes the queued samples to the file and the metrics (loop thread, or
  // Stop() after the loop ended).
  void Drain();
  bool Wanted(const std::string& topic) const;
  // The FileDescriptorSet for a type, or empty if unknown yet.
  std::string SchemaFor(const std::string& type);

  Bus& bus_;
  RecorderOptions options_;

  mutable std::mutex write_mutex_;  // the MCAP writer and the metrics
  std::unique_ptr<mcap::Writer> writer_;
  std::ofstream metrics_csv_;
  std::unique_ptr<MetricsCollector> metrics_;
  RecorderStats stats_;

  mutable std::mutex topics_mutex_;
  mutable std::condition_variable topics_cv_;
  std::map<std::string, TopicSpec> pending_;  // discovered, not subscribed yet
  std::set<std::string> subscribed_;
  std::vector<std::unique_ptr<Reader>> readers_;
  // Schemas from SchemaAnnouncements: type -> serialized FileDescriptorSet.
  std::map<std::string, std::string> announced_;

  struct Hook {
    std::mutex mutex;
    Recorder* recorder = nullptr;
  };
  std::shared_ptr<Hook> hook_;

  // Samples received on bus threads wait here for the loop thread, so that a
  // slow disk never blocks a bus callback (a blocked DDS reader loses samples
  // once the writer's history wraps).
  struct Queued {
    const ChannelInfo* channel;
    bool valid;
    std::uint64_t writer_id;
    std::uint64_t sequence;
    std::uint64_t log_time;
    std::uint64_t publish_time;  // 0 = unknown
    std::size_t offset;          // payload in Batch::bytes
    std::size_t size;
  };
  struct Batch {
    std::vector<Queued> items;
    std::string bytes;
  };
  std::mutex queue_mutex_;
  Batch incoming_;                                           // filled by bus threads
  Batch draining_;                                           // owned by the loop thread
  std::vector<std::unique_ptr<ChannelInfo>> channel_infos_;  // loop thread; stable addresses

  std::atomic<bool> stop_{false};
  std::mutex loop_mutex_;
  std::condition_variable loop_cv_;
  bool wake_ = false;  // under loop_mutex_: discovery or schema news
  std::thread loop_;
  bool stopped_ = false;
};

// The recorder's table: an optional subscription to every core topic it
// records (spec monitor.topics, empty = all), each with the deep `stream`
// reader it creates. Optional: a run need not publish every core topic.
std::vector<TopicDecl> RecorderTopics(const ExperimentSpec& spec);

// The recorder as a component: records to RUN_DIR/recording.mcap with
// metrics.csv and summary.json, RUN_DIR = spec.run_dir, and counts
// `recorded` messages; Stop()s when its run ends.
const ComponentKind& RecorderKind();

}  // namespace direx::monitor
