#include "monitor/recorder.h"

#include "services/runtime/core_topics.h"

#include <google/protobuf/descriptor.h>

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <thread>

#include "direx/idl/schema.pb.h"

namespace direx::monitor {

std::vector<TopicDecl> RecorderTopics(const ExperimentSpec& spec) {
  const auto& wanted = spec.monitor().topics();
  std::vector<TopicDecl> table;
  for (TopicSpec topic : core_topics()) {
    if (!wanted.empty() && std::find(wanted.begin(), wanted.end(), topic.name) == wanted.end())
      continue;
    topic.qos = Qos::kStream;
    TopicDecl decl;
    decl.spec = topic;
    decl.description = "recorded";
    decl.optional = true;
    table.push_back(decl);
  }
  return table;
}

namespace {

class RecorderComponent final : public Component {
 public:
  explicit RecorderComponent(ComponentContext& c)
      : recorded_(c.counters["recorded"]), recorder_(c.bus, OptionsOf(c.spec)) {
    c.log.info("recording to {}/recording.mcap", c.spec.run_dir());
  }
  void run(const std::function<bool()>& stop) override {
    while (!stop()) {
      recorded_ = recorder_.stats().written;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    recorder_.Stop();
    recorded_ = recorder_.stats().written;
  }

 private:
  static RecorderOptions OptionsOf(const ExperimentSpec& spec) {
    if (spec.run_dir().empty()) throw std::invalid_argument("recorder: run_dir is empty");
    RecorderOptions o;
    o.recording_path = spec.run_dir() + "/recording.mcap";
    o.metrics_path = spec.run_dir() + "/metrics.csv";
    o.summary_path = spec.run_dir() + "/summary.json";
    if (spec.monitor().flush_period_s() > 0) o.flush_period_s = spec.monitor().flush_period_s();
    o.topics.assign(spec.monitor().topics().begin(), spec.monitor().topics().end());
    return o;
  }
  std::atomic<uint64_t>& recorded_;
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
  metrics_ = std::make_unique<MetricsCollector>(
      options_.metrics, options_.metrics_path.empty() ? nullptr : &metrics_csv_);
  // The core topics are subscribed at once, before their writers exist, so
  // that nothing of a run is missed while discovery catches up.
  for (TopicSpec spec : core_topics()) {
    if (!Wanted(spec.name)) continue;
    spec.qos = Qos::kStream;
    pending_[spec.name] = spec;
  }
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
    TopicSpec spec;
    spec.name = e.topic;
    spec.type = e.type;
    // A deep reliable transient-local reader matches every direx profile and
    // keeps up with bursts; only the ownership kind must equal the writer's.
    spec.qos = Qos::kStream;
    spec.keyed = e.keyed;
    spec.exclusive_ownership = e.exclusive_ownership;
    pending_[e.topic] = spec;
  }
  {
    std::lock_guard<std::mutex> lock(loop_mutex_);
    wake_ = true;
  }
  loop_cv_.notify_all();
}

std::string Recorder::SchemaFor(const std::string& type) {
  if (const auto* d =
          google::protobuf::DescriptorPool::generated_pool()->FindMessageTypeByName(type)) {
    return FileDescriptorSetFor(d);
  }
  std::lock_guard<std::mutex> lock(topics_mutex_);
  const auto it = announced_.find(type);
  return it == announced_.end() ? std::string() : it->second;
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
    {
      std::lock_guard<std::mutex> lock(write_mutex_);
      const auto schema_id = writer_->AddSchema(spec.type, "protobuf", schema);
      info->id = writer_->AddChannel(
          schema_id, spec.name, "protobuf",
          {{"qos", std::string(to_string(spec.qos))},
           {"keyed", spec.keyed ? "true" : "false"},
           {"exclusive_ownership", spec.exclusive_ownership ? "true" : "false"}});
    }
    const ChannelInfo* channel = info.get();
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

void Recorder::OnSample(const ChannelInfo* channel, const RawSample& s) {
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
    if (!q.valid) {
      // Bytes that are not a direx envelope stay out of the protobuf channel:
      // counted as bad payloads, not recorded.
      ++stats_.invalid;
      continue;
    }
    writer_->Write(q.channel->id, static_cast<std::uint32_t>(q.sequence), q.log_time,
                   q.publish_time ? q.publish_time : q.log_time, payload);
    ++stats_.written;
  }
  // Keep the capacity: no allocation per batch once the rate is steady.
  draining_.items.clear();
  draining_.bytes.clear();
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
      writer_->Flush();
      ++stats_.flushes;
      stats_.written_at_last_flush = stats_.written;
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
  writer_->Close();
  stats_.bytes = writer_->bytes_written();
  metrics_->Finish();
  if (metrics_csv_.is_open()) metrics_csv_.close();
  if (!options_.summary_path.empty()) {
    nlohmann::json summary = metrics_->Summary();
    summary["recorder"] = {{"received", stats_.received}, {"written", stats_.written},
                           {"invalid", stats_.invalid},   {"flushes", stats_.flushes},
                           {"bytes", stats_.bytes},       {"topics", stats_.topics}};
    std::ofstream out(options_.summary_path);
    if (!out) throw std::runtime_error("cannot write '" + options_.summary_path + "'");
    out << summary.dump(2) << '\n';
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
