#include "services/runtime/memory_bus.h"

#include <algorithm>
#include <atomic>
#include <iterator>
#include <map>
#include <mutex>
#include <stdexcept>
#include <utility>
#include <vector>

#include "services/runtime/envelope.h"
#include "services/runtime/rate_gate.h"

namespace direx {
namespace {

struct ReaderState {
  ReaderState(const TopicSpec& t, RawCallback callback, const ReaderOptions& options)
      : topic(t), on_sample(std::move(callback)), gate(options.max_rate_hz) {}
  TopicSpec topic;
  RawCallback on_sample;
  RateGate gate;             // ReaderOptions::max_rate_hz, on arrival
  std::mutex deliver_mutex;  // one delivery at a time per reader
};

struct WriterState {
  TopicSpec topic;
  int32_t strength = 0;
  Guid guid{};
  std::atomic<uint64_t> sequence{0};
};

// All endpoints of one topic. Deliveries take a snapshot of the reader list,
// so a callback may write to another topic (ping-pong) or create endpoints.
struct TopicState {
  std::string type;
  std::vector<std::shared_ptr<ReaderState>> readers;
  // `readers` as a publish sees it: replaced when a reader comes or goes, so that a
  // publish takes a reference instead of copying the list (no allocation per sample).
  std::shared_ptr<const std::vector<std::shared_ptr<ReaderState>>> delivery;
  std::vector<std::shared_ptr<WriterState>> writers;
  uint64_t writers_lost = 0;  // writers removed so far
  // Latched history: last payload per (writer, key).
  std::map<std::pair<const WriterState*, uint32_t>, std::pair<std::string, SampleInfo>> latched;
};

class MemoryBus;

class MemoryWriter final : public Writer {
 public:
  MemoryWriter(MemoryBus* bus, std::shared_ptr<WriterState> state)
      : bus_(bus), state_(std::move(state)) {}
  ~MemoryWriter() override;
  bool write(const google::protobuf::Message& message) override;
  bool write_serialized(std::string_view bytes, uint32_t key, bool envelope) override;
  size_t matched_readers() const override;
  bool wait_for_readers(size_t count, std::chrono::milliseconds) override {
    return matched_readers() >= count;
  }
  bool wait_for_acknowledgments(std::chrono::milliseconds) override { return true; }
  const TopicSpec& topic() const override { return state_->topic; }

 private:
  MemoryBus* bus_;
  std::shared_ptr<WriterState> state_;
  std::string buffer_;
  std::mutex buffer_mutex_;
};

class MemoryReader final : public Reader {
 public:
  MemoryReader(MemoryBus* bus, std::shared_ptr<ReaderState> state)
      : bus_(bus), state_(std::move(state)) {}
  ~MemoryReader() override;
  size_t matched_writers() const override;
  uint64_t lost_writers() const override;
  bool wait_for_writers(size_t count, std::chrono::milliseconds) override {
    return matched_writers() >= count;
  }
  const TopicSpec& topic() const override { return state_->topic; }

 private:
  MemoryBus* bus_;
  std::shared_ptr<ReaderState> state_;
};

class MemoryBus final : public Bus {
 public:
  std::unique_ptr<Writer> create_writer(const TopicSpec& topic,
                                        const WriterOptions& options) override {
    auto state = std::make_shared<WriterState>();
    state->topic = topic;
    state->strength = options.ownership_strength;
    const uint64_t id = ++next_id_;
    for (int i = 0; i < 8; ++i) state->guid[15 - i] = static_cast<uint8_t>(id >> (8 * i));
    {
      std::lock_guard<std::mutex> lock(mutex_);
      TopicState& t = topic_state(topic);
      t.writers.push_back(state);
    }
    announce(topic, true);
    return std::make_unique<MemoryWriter>(this, state);
  }

  std::unique_ptr<Reader> create_reader(const TopicSpec& topic, RawCallback on_sample,
                                        const ReaderOptions& options) override {
    auto state = std::make_shared<ReaderState>(topic, std::move(on_sample), options);
    std::vector<std::pair<std::string, SampleInfo>> history;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      TopicState& t = topic_state(topic);
      t.readers.push_back(state);
      t.delivery = std::make_shared<const std::vector<std::shared_ptr<ReaderState>>>(t.readers);
      if (is_latched(topic.qos)) {
        for (const auto& [key, sample] : t.latched) history.push_back(sample);
      }
    }
    for (const auto& [payload, info] : history) deliver_to(*state, payload, info);
    announce(topic, false);
    return std::make_unique<MemoryReader>(this, state);
  }

  std::vector<DiscoveredEndpoint> discovered_endpoints() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<DiscoveredEndpoint> out;
    for (const auto& [name, t] : topics_) {
      for (const auto& w : t.writers) out.push_back(endpoint(w->topic, true));
      for (const auto& r : t.readers) out.push_back(endpoint(r->topic, false));
    }
    return out;
  }

  void on_discovery(std::function<void(const DiscoveredEndpoint&)> on_endpoint) override {
    for (const auto& e : discovered_endpoints()) on_endpoint(e);
    std::lock_guard<std::mutex> lock(mutex_);
    callbacks_.push_back(std::move(on_endpoint));
  }

  std::vector<LocalEndpoint> local_endpoints() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<LocalEndpoint> out;
    for (const auto& [name, t] : topics_) {
      for (std::size_t i = 0; i < t.writers.size(); ++i)
        out.push_back({name, true, t.readers.size()});
      for (std::size_t i = 0; i < t.readers.size(); ++i)
        out.push_back({name, false, t.writers.size()});
    }
    return out;
  }

  std::string_view kind() const override { return "memory"; }

  bool publish(WriterState& writer, std::string_view payload, uint32_t key) {
    SampleInfo info;
    info.source_time_ns = wall_time_ns();
    info.reception_time_ns = info.source_time_ns;
    info.writer = writer.guid;
    info.writer_sequence = ++writer.sequence;
    std::shared_ptr<const std::vector<std::shared_ptr<ReaderState>>> readers;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      TopicState& t = topics_.at(writer.topic.name);
      if (writer.topic.exclusive_ownership) {
        for (const auto& other : t.writers) {
          if (other->strength > writer.strength) return true;  // not the owner: dropped
        }
      }
      if (is_latched(writer.topic.qos)) t.latched[{&writer, key}] = {std::string(payload), info};
      readers = t.delivery;
    }
    if (readers == nullptr) return true;
    for (const auto& reader : *readers) deliver_to(*reader, payload, info);
    return true;
  }

  uint64_t writers_lost(const TopicSpec& topic) const {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = topics_.find(topic.name);
    return it == topics_.end() ? 0 : it->second.writers_lost;
  }

  size_t count(const TopicSpec& topic, bool writers) const {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = topics_.find(topic.name);
    if (it == topics_.end()) return 0;
    return writers ? it->second.writers.size() : it->second.readers.size();
  }

  void remove(const WriterState* writer) {
    std::lock_guard<std::mutex> lock(mutex_);
    TopicState& t = topics_.at(writer->topic.name);
    t.writers.erase(std::remove_if(t.writers.begin(), t.writers.end(),
                                   [&](const auto& w) { return w.get() == writer; }),
                    t.writers.end());
    ++t.writers_lost;
    for (auto it = t.latched.begin(); it != t.latched.end();) {
      it = it->first.first == writer ? t.latched.erase(it) : std::next(it);
    }
  }

  void remove(const ReaderState* reader) {
    std::lock_guard<std::mutex> lock(mutex_);
    TopicState& t = topics_.at(reader->topic.name);
    t.readers.erase(std::remove_if(t.readers.begin(), t.readers.end(),
                                   [&](const auto& r) { return r.get() == reader; }),
                    t.readers.end());
    t.delivery = std::make_shared<const std::vector<std::shared_ptr<ReaderState>>>(t.readers);
  }

 private:
  static bool is_latched(Qos qos) { return qos == Qos::kLatched || qos == Qos::kBulk; }

  static void deliver_to(ReaderState& reader, std::string_view payload, const SampleInfo& info) {
    if (!reader.gate.pass(info.writer, reader.topic.keyed ? robot_id_of_bytes(payload) : 0)) {
      return;
    }
    RawSample raw;
    raw.topic = reader.topic.name;
    raw.type = reader.topic.type;
    raw.payload = payload;
    raw.info = info;
    std::lock_guard<std::mutex> lock(reader.deliver_mutex);
    reader.on_sample(raw);
  }

  TopicState& topic_state(const TopicSpec& topic) {
    auto [it, inserted] = topics_.try_emplace(topic.name);
    if (inserted) it->second.type = topic.type;
    if (it->second.type != topic.type) {
      throw std::invalid_argument("topic '" + topic.name + "' already carries type " +
                                  it->second.type + ", not " + topic.type);
    }
    return it->second;
  }

  static DiscoveredEndpoint endpoint(const TopicSpec& topic, bool is_writer) {
    DiscoveredEndpoint e;
    e.topic = topic.name;
    e.type = topic.type;
    e.is_writer = is_writer;
    e.reliable = true;
    e.transient_local = is_latched(topic.qos);
    e.exclusive_ownership = topic.exclusive_ownership;
    e.keyed = topic.keyed;
    e.participant_name = "memory";
    return e;
  }

  void announce(const TopicSpec& topic, bool is_writer) {
    std::vector<std::function<void(const DiscoveredEndpoint&)>> callbacks;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      callbacks = callbacks_;
    }
    for (const auto& callback : callbacks) callback(endpoint(topic, is_writer));
  }

  mutable std::mutex mutex_;
  std::map<std::string, TopicState> topics_;
  std::vector<std::function<void(const DiscoveredEndpoint&)>> callbacks_;
  std::atomic<uint64_t> next_id_{0};
};

MemoryWriter::~MemoryWriter() { bus_->remove(state_.get()); }

bool MemoryWriter::write(const google::protobuf::Message& message) {
  std::lock_guard<std::mutex> lock(buffer_mutex_);
  buffer_.clear();
  if (!message.AppendToString(&buffer_)) return false;
  uint32_t key = 0;
  if (state_->topic.keyed) {
    const auto* field = message.GetDescriptor()->FindFieldByNumber(1);
    key = message.GetReflection()->GetUInt32(message, field);
  }
  return bus_->publish(*state_, buffer_, key);
}

bool MemoryWriter::write_serialized(std::string_view bytes, uint32_t key, bool) {
  return bus_->publish(*state_, bytes, key);
}

size_t MemoryWriter::matched_readers() const { return bus_->count(state_->topic, false); }

MemoryReader::~MemoryReader() { bus_->remove(state_.get()); }

size_t MemoryReader::matched_writers() const { return bus_->count(state_->topic, true); }
uint64_t MemoryReader::lost_writers() const { return bus_->writers_lost(state_->topic); }

}  // namespace

std::unique_ptr<Bus> make_memory_bus() { return std::make_unique<MemoryBus>(); }

}  // namespace direx
