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

#include <google/protobuf/descriptor.h>
#include <google/protobuf/dynamic_message.h>
#include <google/protobuf/message.h>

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
  // Samples that do not decode as their topic's type (or are no direx
  // envelope), one JSON line each with the writer's GUID; empty = not kept.
  // They never enter the MCAP, whose channels must decode.
  std::string rejected_path;
  std::size_t rejected_max_bytes = 16 << 20;  // beyond this only counted
  double flush_period_s = 1.0;
  std::vector<std::string> topics;  // empty = every topic
  MetricsParams metrics;
  std::size_t chunk_size = 1 << 20;
};

// Counters of a recorder, readable while it runs.
struct RecorderStats {
  std::uint64_t received = 0;   // samples delivered by the bus
  std::uint64_t written = 0;    // messages written to the file
  std::uint64_t invalid = 0;    // samples whose bytes were no direx envelope (not recorded)
  std::uint64_t rejected = 0;   // samples that did not decode, or were no envelope (not recorded)
  std::uint64_t unwritten = 0;  // decoded samples after a write error (a full disk)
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
  // Empty while the file can be written; after an I/O error (a full disk)
  // the error: the recording ends at its last complete record, the rest is
  // counted as `unwritten`, and Stop() still writes summary.json (its space
  // was reserved at start).
  std::string failure() const;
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
    // Decodes each sample before it is written (loop thread): a generated
    // message, or a dynamic one from the announced schema.
    std::unique_ptr<google::protobuf::DescriptorPool> pool;
    std::unique_ptr<google::protobuf::DynamicMessageFactory> factory;
    std::unique_ptr<google::protobuf::Message> decoder;
    std::uint64_t rejected = 0;
  };
  // Bus threads only queue samples; the loop thread writes them.
  void OnSample(ChannelInfo* channel, const RawSample& sample);
  // Writes the queued samples to the file and the metrics (loop thread, or
  // Stop() after the loop ended).
  void Drain();
  void MakeDecoder(ChannelInfo& channel, const std::string& schema);
  // Called with write_mutex_ held: the first I/O error ends the recording cleanly.
  void Fail(const std::string& what);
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
    ChannelInfo* channel;
    bool valid;
    Guid writer;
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
  // Called with write_mutex_ held: keeps a sample that does not decode out of
  // the MCAP, in the side file.
  void Reject(ChannelInfo& channel, const Queued& q, std::string_view payload, const char* reason);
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
  std::string failure_;     // under write_mutex_
  std::ofstream rejected_;  // under write_mutex_
  std::size_t rejected_bytes_ = 0;
};

// The table of a tool that follows a whole run (the recorder, the live view
// bridge): an optional subscription to each core topic of `wanted` (empty =
// all), with the deep `stream` reader it creates (observed_core_topics(),
// services/runtime/core_topics.h). Optional: a run need not publish every
// core topic.
std::vector<TopicDecl> ObserverTopics(const std::vector<std::string>& wanted,
                                      const std::string& description);

// The recorder's table: ObserverTopics of spec monitor.topics, "recorded".
std::vector<TopicDecl> RecorderTopics(const ExperimentSpec& spec);

// The recorder as a component: records to RUN_DIR/recording.mcap with
// metrics.csv and summary.json, RUN_DIR = spec.run_dir, and counts
// `recorded` messages; Stop()s when its run ends.
const ComponentKind& RecorderKind();

}  // namespace direx::monitor
