// The message bus of direx: a small interface between services and the
// middleware. Two implementations: Fast DDS (services/runtime/dds_bus.h) for
// real runs, and an in-memory bus (services/runtime/memory_bus.h) for
// single-process tests and as the baseline that DDS overhead is measured
// against. Services see only this header and the typed wrappers in topic.h.
//
// Wire format: every topic carries one protobuf message type, and the DDS type
// name is the message's full name (e.g. "direx.SensorSample"). Keyed topics
// are keyed by the message's `robot_id` field, which by convention is field 1
// (uint32) of every per-robot message.
#pragma once

#include <google/protobuf/message.h>

#include <array>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

namespace direx {

// Named quality-of-service profiles. Services choose one per topic; no
// per-call tweaks (see docs/runtime.md for the exact DDS policies).
enum class Qos {
  // Sensor samples, controller state, metrics: reliable, keep the last 1024
  // samples per robot; transient local, so that nothing written between the
  // two directions of discovery is lost, even in a burst (a late joiner gets
  // up to those 1024: 10 s at 100 Hz).
  kStream,
  // Motor commands and control requests: reliable, transient local, keep last
  // 4 per robot, writer liveliness lease 500 ms so that a dead writer is
  // noticed quickly (ownership failover).
  kCommand,
  // State that late joiners need (schemas, episode status): reliable,
  // transient local, keep last 1 per robot.
  kLatched,
  // Large messages (models, MB-sized): like kLatched, sized for fragmentation.
  kBulk,
};

std::string_view to_string(Qos qos);
// Parses "stream", "command", "latched" or "bulk"; throws std::invalid_argument.
Qos qos_from_string(std::string_view name);

// A topic as services declare it.
struct TopicSpec {
  std::string name;  // e.g. "sensors"
  std::string type;  // protobuf full name, e.g. "direx.SensorSample"
  Qos qos = Qos::kStream;
  bool keyed = false;                // keyed by robot_id (field 1)
  bool exclusive_ownership = false;  // the strongest live writer wins (motors)
};

// Builds the TopicSpec of a topic carrying message type Msg.
template <class Msg>
TopicSpec topic_of(std::string name, Qos qos, bool exclusive_ownership = false) {
  TopicSpec spec;
  spec.name = std::move(name);
  spec.type = Msg::descriptor()->full_name();
  spec.qos = qos;
  const auto* key = Msg::descriptor()->FindFieldByNumber(1);
  spec.keyed = key != nullptr && key->name() == "robot_id" &&
               key->type() == google::protobuf::FieldDescriptor::TYPE_UINT32;
  spec.exclusive_ownership = exclusive_ownership;
  return spec;
}

using Guid = std::array<uint8_t, 16>;

// What the bus knows about a received sample besides its bytes.
struct SampleInfo {
  int64_t source_time_ns = 0;     // writer's clock at write, ns since the Unix epoch
  int64_t reception_time_ns = 0;  // reader's clock at reception
  Guid writer{};                  // identifies the writer
  uint64_t writer_sequence = 0;   // per-writer sequence number, starts at 1
};

// A received sample, before decoding. `payload` is the serialized protobuf
// message; `valid` is false when the bytes on the wire were not a direx
// envelope at all (then `payload` holds the raw wire bytes).
struct RawSample {
  std::string_view topic;
  std::string_view type;
  std::string_view payload;
  bool valid = true;
  SampleInfo info;
};

using RawCallback = std::function<void(const RawSample&)>;

struct WriterOptions {
  // With exclusive ownership: the writer's strength (higher wins).
  int32_t ownership_strength = 0;
  // Hand samples to a sending thread that packs several into one datagram
  // (DDS asynchronous publish mode): about half the CPU per sample at high
  // rates, at the cost of a thread hop of latency. Off for lock-step loops.
  bool asynchronous = false;
};

struct ReaderOptions {
  // At most this many samples per second of each writer and robot, in bursts
  // of a second's worth (services/runtime/rate_gate.h). Over DDS a direx writer leaves the others
  // out before it sends (a content filter evaluated by the writer), so a decimating viewer costs
  // neither the writers nor itself the samples it does not want; from other writers, and on the
  // in-memory bus, the reader skips them on arrival. Skipped samples are not losses. 0: every
  // sample.
  double max_rate_hz = 0;
};

class Writer {
 public:
  virtual ~Writer() = default;
  // Serializes and sends. Returns false if the middleware refused the sample.
  virtual bool write(const google::protobuf::Message& message) = 0;
  // Sends already serialized protobuf bytes (replay, bridges, fault tests).
  // With `envelope = false` the bytes are sent as the whole DDS payload,
  // bypassing the direx envelope: only for fault-injection tests.
  virtual bool write_serialized(std::string_view bytes, uint32_t key = 0, bool envelope = true) = 0;
  virtual size_t matched_readers() const = 0;
  // Waits until at least `count` readers have matched, or the timeout.
  virtual bool wait_for_readers(size_t count, std::chrono::milliseconds timeout) = 0;
  // Waits until every reliable reader acknowledged everything written.
  virtual bool wait_for_acknowledgments(std::chrono::milliseconds timeout) = 0;
  virtual const TopicSpec& topic() const = 0;
};

class Reader {
 public:
  virtual ~Reader() = default;
  virtual size_t matched_writers() const = 0;
  // Writers unmatched so far (a participant whose lease ended, a deleted writer);
  // never decreases. A loss shows here even when another writer matched meanwhile
  // and matched_writers() is back where it was.
  virtual uint64_t lost_writers() const = 0;
  virtual bool wait_for_writers(size_t count, std::chrono::milliseconds timeout) = 0;
  virtual const TopicSpec& topic() const = 0;
};

// A writer or reader seen through discovery (possibly in another process).
struct DiscoveredEndpoint {
  std::string topic;
  std::string type;
  bool is_writer = false;
  bool reliable = false;
  bool transient_local = false;
  bool exclusive_ownership = false;
  int32_t ownership_strength = 0;
  bool keyed = false;
  Guid guid{};
  std::string participant_name;
};

// One of this bus's own writers or readers, with the number of peers it has
// matched so far (the launcher's start barrier waits on these).
struct LocalEndpoint {
  std::string topic;
  bool is_writer = false;
  size_t matched = 0;
};

class Bus {
 public:
  virtual ~Bus() = default;
  virtual std::unique_ptr<Writer> create_writer(const TopicSpec& topic,
                                                const WriterOptions& options = {}) = 0;
  // `on_sample` runs on a bus thread (for the in-memory bus: the writer's
  // thread) and must not block for long. Samples of one reader are delivered
  // one at a time, in order.
  virtual std::unique_ptr<Reader> create_reader(const TopicSpec& topic, RawCallback on_sample,
                                                const ReaderOptions& options = {}) = 0;
  // Every remote or local endpoint known so far.
  virtual std::vector<DiscoveredEndpoint> discovered_endpoints() const = 0;
  // Calls `on_endpoint` for every endpoint discovered from now on (and, once,
  // for those already known). Used by the recorder to follow new topics.
  virtual void on_discovery(std::function<void(const DiscoveredEndpoint&)> on_endpoint) = 0;
  // Every writer and reader created on this bus and still alive.
  virtual std::vector<LocalEndpoint> local_endpoints() const = 0;
  virtual std::string_view kind() const = 0;  // "dds" or "memory"
};

// Wall clock in ns since the Unix epoch (publish/log times).
int64_t wall_time_ns();

}  // namespace direx
