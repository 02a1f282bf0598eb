#include "monitor/recorder.h"

#include <google/protobuf/descriptor.h>
#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <stdexcept>
#include <thread>

#include "direx/idl/schema.pb.h"
#include "monitor/segments.h"
#include "services/runtime/core_topics.h"

namespace direx::monitor {

namespace {
constexpr std::size_t kSummaryReserve = 256 << 10;
// A queued batch keeps at most this much capacity between drains: 50 ms of
// samples at 300,000 a second, or 2 MiB of payload.
constexpr std::size_t kKeptBatchSamples = 16 << 10;
constexpr std::size_t kKeptBatchBytes = 2 << 20;

std::string HexOf(const void* data, std::size_t size) {
  static const char* const kDigits = "0123456789abcdef";
  const auto* bytes = static_cast<const unsigned char*>(data);
  std::string hex;
  hex.reserve(2 * size);
  for (std::size_t i = 0; i < size; ++i) {
    hex += kDigits[bytes[i] >> 4];
    hex += kDigits[bytes[i] & 15];
  }
  return hex;
}
}  // namespace

std::vector<TopicDecl> ObserverTopics(const std::vector<std::string>& wanted,
                                      const std::string& description) {
  std::vector<TopicDecl> table;
  for (const TopicSpec& topic : observed_core_topics(wanted)) {
    TopicDecl decl;
    decl.spec = topic;
    decl.description = description;
    decl.optional = true;
    table.push_back(decl);
  }
  return table;
}

std::vector<TopicDecl> RecorderTopics(const ExperimentSpec& spec) {
  return ObserverTopics({spec.monitor().topics().begin(), spec.monitor().topics().end()},
                        "recorded");
}

namespace {

class RecorderComponent final : public Component {
 public:
  explicit RecorderComponent(ComponentContext& c)
      : counters_(c.counters),
        recorded_(c.counters["recorded"]),
        rejected_(c.counters["rejected_samples"]),
        recorder_(c.bus, OptionsOf(c.spec)) {
    c.log.info("recording in {} (the next segment: monitor/segments.h)", c.spec.run_dir());
  }
  void run(const std::function<bool()>& stop) override {
    while (!stop() && recorder_.failure().empty()) {
      Publish();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    recorder_.Stop();
    Publish();
    // A full disk ends the recording cleanly, and the service with exit 1.
    if (!recorder_.failure().empty()) counters_.report_fault("recorder: " + recorder_.failure());
  }

 private:
  static RecorderOptions OptionsOf(const ExperimentSpec& spec) {
    if (spec.run_dir().empty()) throw std::invalid_argument("recorder: run_dir is empty");
    RecorderOptions o;
    // A restarted recorder goes on in the next segment (monitor/segments.h).
    const SegmentFiles files = next_segment_files(spec.run_dir());
    o.recording_path = files.recording;
    o.metrics_path = files.metrics;
    o.summary_path = files.summary;
    o.rejected_path = files.rejected;
    if (spec.monitor().flush_period_s() > 0) o.flush_period_s = spec.monitor().flush_period_s();
    o.topics.assign(spec.monitor().topics().begin(), spec.monitor().topics().end());
    return o;
  }
  void Publish() {
    const RecorderStats s = recorder_.stats();
    recorded_ = s.written;
    rejected_ = s.rejected;
  }
  Counters& counters_;
  std::atomic<uint64_t>& recorded_;
  std::atomic<uint64_t>& rejected_;
  Recorder recorder_;
};

}  // namespace

const ComponentKind& RecorderKind() {
  static const ComponentKind kind{
      "recorder",
      "direx-monitor",
      "Records every direx topic of a run to MCAP, with metrics.csv and summary.json.",
      RecorderTopics,
      nullptr,
      [](ComponentContext& c) -> std::unique_ptr<Component> {
        return std::make_unique<RecorderComponent>(c);
      },
      /*drives_time=*/false};
  return kind;
}

Recorder::Recorder(Bus& bus, RecorderOptions options) : bus_(bus), options_(std::move(options)) {
  if (!(options_.flush_period_s > 0)) {
    throw std::invalid_argument("recorder: flush_period_s must be > 0");
  }
  mcap::WriterOptions w;
  w.chunk_size = options_.chunk_size;
  writer_ = std::make_unique<mcap::Writer>(options_.recording_path, w);
  if (!options_.metrics_path.empty()) {
    metrics_csv_.open(options_.metrics_path);
    if (!metrics_csv_) throw std::runtime_error("cannot write '" + options_.metrics_path + "'");
  }
  // summary.json's space is taken now, so that a disk that fills during the
  // run still has room for it: Stop() writes over the reservation.
  if (!options_.summary_path.empty()) {
    std::ofstream reserve(options_.summary_path, std::ios::binary | std::ios::trunc);
    const std::string head = R"({"recorder": {"state": "recording"}})";
    reserve << head << std::string(kSummaryReserve - head.size() - 1, ' ') << '\n';
    if (!reserve.flush()) throw std::runtime_error("cannot write '" + options_.summary_path + "'");
  }
  metrics_ = std::make_unique<MetricsCollector>(
      options_.metrics, options_.metrics_path.empty() ? nullptr : &metrics_csv_);
  // The core topics are subscribed at once, before their writers exist, so
  // that nothing of a run is missed while discovery catches up.
  for (const TopicSpec& spec : observed_core_topics(options_.topics)) pending_[spec.name] = spec;
  SubscribePending();
  loop_ = std::thread([this] { Loop(); });
  // The bus keeps its discovery callbacks for its lifetime: they reach this
  // recorder through a hook that Stop() cuts.
  hook_ = std::make_shared<Hook>();
  hook_->recorder = this;
  bus_.on_discovery([hook = hook_](const DiscoveredEndpoint& e) {
    std::lock_guard<std::mutex> lock(hook->mutex);
    if (hook->recorder != nullptr) hook->recorder->OnEndpoint(e);
  });
}

Recorder::~Recorder() {
  try {
    Stop();
  } catch (const std::exception&) {
    // Destructors do not throw; the data section flushed so far stays readable.
  }
}

bool Recorder::Wanted(const std::string& topic) const {
  return options_.topics.empty() ||
         std::find(options_.topics.begin(), options_.topics.end(), topic) != options_.topics.end();
}

void Recorder::OnEndpoint(const DiscoveredEndpoint& e) {
  // Runs on a discovery thread: only note the topic; the loop subscribes.
  if (!e.is_writer || e.topic.empty() || e.type.empty() || !Wanted(e.topic) || stop_) return;
  {
    std::lock_guard<std::mutex> lock(topics_mutex_);
    if (subscribed_.count(e.topic) || pending_.count(e.topic)) return;
    pending_[e.topic] = observed_topic(e);
  }
  {
    std::lock_guard<std::mutex> lock(loop_mutex_);
    wake_ = true;
  }
  loop_cv_.notify_all();
}

std::string Recorder::SchemaFor(const std::string& type) {
  std::lock_guard<std::mutex> lock(topics_mutex_);
  return SchemaOf(type, announced_);
}

void Recorder::SubscribePending() {
  std::vector<TopicSpec> todo;
  {
    std::lock_guard<std::mutex> lock(topics_mutex_);
    for (const auto& [name, spec] : pending_) todo.push_back(spec);
  }
  for (const TopicSpec& spec : todo) {
    if (stop_) return;
    const std::string schema = SchemaFor(spec.type);
    if (schema.empty()) continue;  // wait for a schema announcement
    auto info = std::make_unique<ChannelInfo>();
    info->topic = spec.name;
    info->type = spec.type;
    MakeDecoder(*info, schema);
    {
      std::lock_guard<std::mutex> lock(write_mutex_);
      if (!failure_.empty()) return;
      try {
        const auto schema_id = writer_->AddSchema(spec.type, "protobuf", schema);
        info->id = writer_->AddChannel(
            schema_id, spec.name, "protobuf",
            {{"qos", std::string(to_string(spec.qos))},
             {"keyed", spec.keyed ? "true" : "false"},
             {"exclusive_ownership", spec.exclusive_ownership ? "true" : "false"}});
      } catch (const std::exception& e) {
        Fail(e.what());
        return;
      }
    }
    ChannelInfo* channel = info.get();
    channel_infos_.push_back(std::move(info));
    auto reader =
        bus_.create_reader(spec, [this, channel](const RawSample& s) { OnSample(channel, s); });
    std::size_t topics = 0;
    {
      std::lock_guard<std::mutex> lock(topics_mutex_);
      pending_.erase(spec.name);
      subscribed_.insert(spec.name);
      readers_.push_back(std::move(reader));
      topics = subscribed_.size();
    }
    {
      std::lock_guard<std::mutex> lock(write_mutex_);
      stats_.topics = topics;
    }
    topics_cv_.notify_all();
  }
}

void Recorder::MakeDecoder(ChannelInfo& channel, const std::string& schema) {
  using google::protobuf::DescriptorPool;
  if (const auto* d = DescriptorPool::generated_pool()->FindMessageTypeByName(channel.type)) {
    channel.decoder.reset(
        google::protobuf::MessageFactory::generated_factory()->GetPrototype(d)->New());
    return;
  }
  google::protobuf::FileDescriptorSet files;
  if (!files.ParseFromString(schema)) return;
  channel.pool = std::make_unique<DescriptorPool>();
  for (const auto& file : files.file()) channel.pool->BuildFile(file);
  const auto* d = channel.pool->FindMessageTypeByName(channel.type);
  if (d == nullptr) return;
  channel.factory = std::make_unique<google::protobuf::DynamicMessageFactory>(channel.pool.get());
  channel.decoder.reset(channel.factory->GetPrototype(d)->New());
}

void Recorder::Reject(ChannelInfo& channel, const Queued& q, std::string_view payload,
                      const char* reason) {
  ++stats_.rejected;
  ++channel.rejected;
  if (options_.rejected_path.empty() || rejected_bytes_ >= options_.rejected_max_bytes) return;
  if (!rejected_.is_open()) rejected_.open(options_.rejected_path, std::ios::app);
  const std::string line =
      nlohmann::json{
          {"topic", channel.topic},
          {"type", channel.type},
          {"reason", reason},
          {"writer_guid", HexOf(q.writer.data(), q.writer.size())},
          {"writer_sequence", q.sequence},
          {"log_time_ns", q.log_time},
          {"size", payload.size()},
          {"payload_hex", HexOf(payload.data(), std::min<std::size_t>(payload.size(), 4096))}}
          .dump();
  rejected_ << line << '\n';
  rejected_bytes_ += line.size() + 1;
}

void Recorder::Fail(const std::string& what) {
  if (!failure_.empty()) return;
  failure_ = what;
  writer_->Abandon();
}

std::string Recorder::failure() const {
  std::lock_guard<std::mutex> lock(write_mutex_);
  return failure_;
}

void Recorder::OnSample(ChannelInfo* channel, const RawSample& s) {
  if (s.valid && channel->type == "direx.SchemaAnnouncement") {
    SchemaAnnouncement a;
    if (a.ParseFromArray(s.payload.data(), static_cast<int>(s.payload.size()))) {
      const std::string files = a.files().SerializeAsString();
      bool added = false;
      {
        std::lock_guard<std::mutex> lock(topics_mutex_);
        for (const auto& t : a.topics()) added |= announced_.emplace(t.type(), files).second;
      }
      if (added) {
        {
          std::lock_guard<std::mutex> lock(loop_mutex_);
          wake_ = true;
        }
        loop_cv_.notify_all();
      }
    }
  }
  Queued q;
  q.channel = channel;
  q.valid = s.valid;
  q.writer = s.info.writer;
  q.sequence = s.info.writer_sequence;
  // FNV-1a of the writer's GUID: a map key for its sequence numbers.
  q.writer_id = 1469598103934665603ULL;
  for (std::uint8_t b : s.info.writer) q.writer_id = (q.writer_id ^ b) * 1099511628211ULL;
  q.log_time = s.info.reception_time_ns > 0 ? static_cast<std::uint64_t>(s.info.reception_time_ns)
                                            : static_cast<std::uint64_t>(wall_time_ns());
  q.publish_time =
      s.info.source_time_ns > 0 ? static_cast<std::uint64_t>(s.info.source_time_ns) : 0;
  q.size = s.payload.size();
  std::lock_guard<std::mutex> lock(queue_mutex_);
  q.offset = incoming_.bytes.size();
  incoming_.bytes.append(s.payload.data(), s.payload.size());
  incoming_.items.push_back(q);
}

void Recorder::Drain() {
  {
    std::lock_guard<std::mutex> lock(queue_mutex_);
    std::swap(incoming_, draining_);
  }
  std::lock_guard<std::mutex> lock(write_mutex_);
  for (const Queued& q : draining_.items) {
    const std::string_view payload(draining_.bytes.data() + q.offset, q.size);
    ++stats_.received;
    ReceivedMessage m;
    m.topic = q.channel->topic;
    m.type = q.channel->type;
    m.log_time_ns = q.log_time;
    m.publish_time_ns = q.publish_time;
    m.payload = payload;
    m.valid = q.valid;
    m.writer_id = q.writer_id;
    m.writer_sequence = q.sequence;
    metrics_->Add(m);
    // Only what decodes as its topic's type goes into the MCAP: one foreign
    // or corrupt sample would break every reader of the channel.
    if (!q.valid) {
      ++stats_.invalid;
      Reject(*q.channel, q, payload, "not a direx envelope");
      continue;
    }
    if (q.channel->decoder != nullptr &&
        !q.channel->decoder->ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
      Reject(*q.channel, q, payload, "does not decode");
      continue;
    }
    if (!failure_.empty()) {
      ++stats_.unwritten;
      continue;
    }
    try {
      writer_->Write(q.channel->id, static_cast<std::uint32_t>(q.sequence), q.log_time,
                     q.publish_time ? q.publish_time : q.log_time, payload);
      ++stats_.written;
    } catch (const std::exception& e) {
      ++stats_.unwritten;
      Fail(e.what());
    }
  }
  // Keep the capacity of a steady batch: no allocation per batch once the
  // rate is steady. A backlog (the loop held up by a slow disk or a busy
  // machine: 45 MiB after a 9 s stall at 34,000 samples/s) gives its memory
  // back, or every stall of a long run would leave its peak resident
  // (issue 15, the soak).
  draining_.items.clear();
  draining_.bytes.clear();
  if (draining_.items.capacity() > kKeptBatchSamples ||
      draining_.bytes.capacity() > kKeptBatchBytes) {
    // (Not `= Batch{}`: moving an empty string in keeps the old buffer.)
    draining_.items.shrink_to_fit();
    draining_.bytes.shrink_to_fit();
    malloc_trim(0);
  }
}

void Recorder::Loop() {
  const auto period = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(options_.flush_period_s));
  const auto drain_period =
      std::min<std::chrono::steady_clock::duration>(period, std::chrono::milliseconds(50));
  auto next_flush = std::chrono::steady_clock::now() + period;
  while (!stop_) {
    SubscribePending();
    {
      std::unique_lock<std::mutex> lock(loop_mutex_);
      loop_cv_.wait_until(lock,
                          std::min(next_flush, std::chrono::steady_clock::now() + drain_period),
                          [&] { return wake_ || stop_; });
      wake_ = false;
    }
    Drain();
    if (std::chrono::steady_clock::now() >= next_flush) {
      std::lock_guard<std::mutex> lock(write_mutex_);
      if (failure_.empty()) {
        try {
          writer_->Flush();
          ++stats_.flushes;
          stats_.written_at_last_flush = stats_.written;
        } catch (const std::exception& e) {
          Fail(e.what());
        }
      }
      stats_.bytes = writer_->bytes_written();
      next_flush += period;
      const auto now = std::chrono::steady_clock::now();
      if (next_flush < now) next_flush = now + period;
    }
  }
}

void Recorder::Stop() {
  if (stop_.exchange(true)) return;
  {
    std::lock_guard<std::mutex> lock(hook_->mutex);
    hook_->recorder = nullptr;
  }
  {
    std::lock_guard<std::mutex> lock(loop_mutex_);
    wake_ = true;
  }
  loop_cv_.notify_all();
  if (loop_.joinable()) loop_.join();
  // No callbacks after the readers are gone; then write what they queued.
  std::vector<std::unique_ptr<Reader>> readers;
  {
    std::lock_guard<std::mutex> lock(topics_mutex_);
    readers.swap(readers_);
  }
  readers.clear();
  Drain();
  std::lock_guard<std::mutex> lock(write_mutex_);
  stopped_ = true;
  if (failure_.empty()) {
    try {
      writer_->Close();
    } catch (const std::exception& e) {
      Fail(e.what());
    }
  }
  stats_.bytes = writer_->bytes_written();
  metrics_->Finish();
  if (metrics_csv_.is_open()) metrics_csv_.close();
  if (rejected_.is_open()) rejected_.close();
  if (!options_.summary_path.empty()) {
    nlohmann::json summary = metrics_->Summary();
    nlohmann::json rejected = nlohmann::json::object();
    for (const auto& c : channel_infos_) {
      if (c->rejected > 0) rejected[c->topic] = c->rejected;
    }
    summary["recorder"] = {
        {"received", stats_.received},   {"written", stats_.written},
        {"invalid", stats_.invalid},     {"rejected", stats_.rejected},
        {"rejected_by_topic", rejected}, {"unwritten", stats_.unwritten},
        {"flushes", stats_.flushes},     {"bytes", stats_.bytes},
        {"topics", stats_.topics},       {"state", failure_.empty() ? "complete" : "truncated"}};
    if (!failure_.empty()) summary["recorder"]["error"] = failure_;
    // Over the reservation made at start, then cut to its length: no new
    // space is needed unless the summary outgrew it.
    const std::string text = summary.dump(2) + "\n";
    std::fstream out(options_.summary_path, std::ios::in | std::ios::out | std::ios::binary);
    if (!out || !(out << text) || !out.flush()) {
      throw std::runtime_error("cannot write '" + options_.summary_path + "'");
    }
    out.close();
    std::error_code ec;
    std::filesystem::resize_file(options_.summary_path, text.size(), ec);
  }
}

RecorderStats Recorder::stats() const {
  std::lock_guard<std::mutex> lock(write_mutex_);
  return stats_;
}

std::vector<std::string> Recorder::subscribed_topics() const {
  std::lock_guard<std::mutex> lock(topics_mutex_);
  return {subscribed_.begin(), subscribed_.end()};
}

bool Recorder::WaitForTopics(std::size_t count, std::chrono::milliseconds timeout) const {
  std::unique_lock<std::mutex> lock(topics_mutex_);
  return topics_cv_.wait_for(lock, timeout, [&] { return subscribed_.size() >= count; });
}

nlohmann::json Recorder::Summary() const {
  std::lock_guard<std::mutex> lock(write_mutex_);
  return metrics_->Summary();
}

}  // namespace direx::monitor
