#include "monitor/bridge.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/dynamic_message.h>

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <thread>

#include "direx/idl/schema.pb.h"
#include "monitor/mcap_reader.h"
#include "monitor/proto_schema.h"
#include "monitor/replay.h"
#include "services/runtime/core_topics.h"

namespace direx::monitor {

namespace {

const google::protobuf::Descriptor* LinkedType(const std::string& type) {
  return google::protobuf::DescriptorPool::generated_pool()->FindMessageTypeByName(type);
}

}  // namespace

Bridge::Bridge(Bus& bus, BridgeServer& server, BridgeOptions options)
    : bus_(bus), server_(server), options_(std::move(options)) {
  // Writers of the client topics exist from the start, so that discovery has
  // matched them with the sim before the first button press.
  for (const std::string& name : options_.client_topics) {
    writers_[name] = bus_.create_writer(core_topic(name));
  }
  server_.OnClientPublication([this](const ClientPublication& p) { OnPublication(p); });
  // Announced schemas make foreign types streamable.
  schema_reader_ = bus_.create_reader(core_topic("schema"), [this](const RawSample& s) {
    SchemaAnnouncement a;
    if (!s.valid || !a.ParseFromArray(s.payload.data(), static_cast<int>(s.payload.size()))) return;
    bool news = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const auto& t : a.topics()) {
        if (!announced_.count(t.type())) {
          announced_[t.type()] = a.files().SerializeAsString();
          news = true;
        }
      }
    }
    if (news) {
      std::lock_guard<std::mutex> lock(loop_mutex_);
      wake_ = true;
      loop_cv_.notify_all();
    }
  });
  // The core topics at once: nothing of a run is missed while discovery
  // catches up (a deep reliable transient-local reader matches every profile).
  for (TopicSpec spec : core_topics()) {
    if (!Wanted(spec.name)) continue;
    spec.qos = Qos::kStream;
    pending_[spec.name] = spec;
  }
  SubscribePending();
  loop_ = std::thread([this] {
    while (!stop_) {
      {
        std::unique_lock<std::mutex> lock(loop_mutex_);
        loop_cv_.wait_for(lock, std::chrono::milliseconds(200), [this] { return wake_ || stop_; });
        wake_ = false;
      }
      if (!stop_) SubscribePending();
    }
  });
  hook_ = std::make_shared<Hook>();
  hook_->bridge = this;
  bus_.on_discovery([hook = hook_](const DiscoveredEndpoint& e) {
    std::lock_guard<std::mutex> lock(hook->mutex);
    if (hook->bridge != nullptr) hook->bridge->OnEndpoint(e);
  });
}

Bridge::~Bridge() {
  {
    std::lock_guard<std::mutex> lock(hook_->mutex);
    hook_->bridge = nullptr;
  }
  {
    std::lock_guard<std::mutex> lock(loop_mutex_);
    stop_ = true;
  }
  loop_cv_.notify_all();
  if (loop_.joinable()) loop_.join();
  server_.OnClientPublication({});
  std::lock_guard<std::mutex> lock(mutex_);
  readers_.clear();
  schema_reader_.reset();
  writers_.clear();
}

bool Bridge::Wanted(const std::string& topic) const {
  return options_.topics.empty() ||
         std::find(options_.topics.begin(), options_.topics.end(), topic) != options_.topics.end();
}

void Bridge::OnEndpoint(const DiscoveredEndpoint& e) {
  if (!e.is_writer || e.topic.empty() || e.type.empty() || !Wanted(e.topic) || stop_) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (subscribed_.count(e.topic) || pending_.count(e.topic)) return;
    TopicSpec spec;
    spec.name = e.topic;
    spec.type = e.type;
    spec.qos = Qos::kStream;
    spec.keyed = e.keyed;
    spec.exclusive_ownership = e.exclusive_ownership;
    pending_[e.topic] = spec;
  }
  std::lock_guard<std::mutex> lock(loop_mutex_);
  wake_ = true;
  loop_cv_.notify_all();
}

void Bridge::SubscribePending() {
  std::vector<std::pair<TopicSpec, std::string>> todo;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [name, spec] : pending_) {
      std::string schema;
      if (const auto* d = LinkedType(spec.type)) {
        schema = FileDescriptorSetFor(d);
      } else if (const auto it = announced_.find(spec.type); it != announced_.end()) {
        schema = it->second;
      }
      if (!schema.empty()) todo.emplace_back(spec, schema);
    }
  }
  for (const auto& [spec, schema] : todo) {
    ChannelAdvertisement ad;
    ad.topic = spec.name;
    ad.schema_name = spec.type;
    ad.schema = schema;
    const std::uint32_t channel = server_.AddChannel(ad);
    const bool keyed = spec.keyed;
    auto reader = bus_.create_reader(spec, [this, channel, keyed](const RawSample& s) {
      ++received_;
      // Reception time, as the recorder logs it (monitor/recorder.h).
      server_.Publish(channel, static_cast<std::uint64_t>(s.info.reception_time_ns), s.payload,
                      keyed ? RobotIdOf(s.payload) : 0);
    });
    std::lock_guard<std::mutex> lock(mutex_);
    pending_.erase(spec.name);
    subscribed_.insert(spec.name);
    readers_.push_back(std::move(reader));
  }
}

void Bridge::OnPublication(const ClientPublication& p) {
  const auto refuse = [&](const std::string& why) {
    ++refused_;
    server_.SendStatus(2, "publication on '" + p.topic + "' refused: " + why, p.client);
  };
  const auto it = writers_.find(p.topic);
  if (it == writers_.end()) {
    std::string allowed;
    for (const auto& [name, w] : writers_) allowed += (allowed.empty() ? "" : ", ") + name;
    return refuse("clients may publish only on " + allowed);
  }
  Writer& writer = *it->second;
  if (p.encoding != "protobuf") return refuse("encoding '" + p.encoding + "', expected protobuf");
  if (!p.schema_name.empty() && p.schema_name != writer.topic().type) {
    return refuse("schema '" + p.schema_name + "', expected " + writer.topic().type);
  }
  // Only well-formed messages of the topic's type reach the run.
  const auto* d = LinkedType(writer.topic().type);
  std::unique_ptr<google::protobuf::Message> m(
      google::protobuf::MessageFactory::generated_factory()->GetPrototype(d)->New());
  if (!m->ParseFromArray(p.payload.data(), static_cast<int>(p.payload.size()))) {
    return refuse("not a " + writer.topic().type + " (" + DescribeBytes(p.payload) + ")");
  }
  const bool ok =
      writer.write_serialized(p.payload, writer.topic().keyed ? RobotIdOf(p.payload) : 0);
  if (!ok) return refuse("the bus refused the sample");
  ++forwarded_;
}

BridgeStats Bridge::stats() const {
  BridgeStats s;
  s.received = received_;
  s.forwarded = forwarded_;
  s.refused = refused_;
  std::lock_guard<std::mutex> lock(mutex_);
  s.topics = subscribed_.size();
  return s;
}

BridgeReplayStats ReplayToBridge(BridgeServer& server, const std::string& path,
                                 const BridgeReplayOptions& options,
                                 const std::function<bool()>& should_stop) {
  if (!(options.rate > 0)) throw std::invalid_argument("bridge replay: rate must be > 0");
  const auto stop = [&] { return should_stop && should_stop(); };
  const auto wanted = [&](const std::string& topic) {
    return options.topics.empty() ||
           std::find(options.topics.begin(), options.topics.end(), topic) != options.topics.end();
  };
  BridgeReplayStats stats;
  // First pass: the channels, so that a client sees every one before the
  // first message.
  std::map<std::uint16_t, std::uint32_t> channel_of;  // MCAP channel -> bridge channel
  {
    mcap::Reader reader(path);
    reader.Scan(
        [&](const mcap::Channel& channel, const mcap::Schema* schema, const mcap::MessageView&) {
          if (channel_of.count(channel.id) || schema == nullptr || !wanted(channel.topic)) return;
          ChannelAdvertisement ad;
          ad.topic = channel.topic;
          ad.encoding = channel.message_encoding;
          ad.schema_name = schema->name;
          ad.schema = schema->data;
          ad.schema_encoding = schema->encoding;
          channel_of[channel.id] = server.AddChannel(ad);
        });
  }
  stats.channels = channel_of.size();
  while (options.wait_for_subscriber && server.subscriptions() == 0 && !stop()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  mcap::Reader reader(path);
  struct Stopped {};
  const auto wall0 = std::chrono::steady_clock::now();
  std::uint64_t t0 = 0, last = 0;
  bool first = true;
  try {
    const auto scan = reader.Scan([&](const mcap::Channel& channel, const mcap::Schema*,
                                      const mcap::MessageView& m) {
      const auto it = channel_of.find(channel.id);
      if (it == channel_of.end()) return;
      if (first) {
        t0 = m.log_time;
        first = false;
      }
      last = std::max(last, m.log_time);
      // Wait for the message's time in slices, so that a stop is seen.
      const auto due = wall0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                   std::chrono::duration<double>(
                                       static_cast<double>(m.log_time - std::min(t0, m.log_time)) *
                                       1e-9 / options.rate));
      while (std::chrono::steady_clock::now() < due) {
        if (stop()) throw Stopped{};
        std::this_thread::sleep_until(
            std::min(due, std::chrono::steady_clock::now() + std::chrono::milliseconds(50)));
      }
      if (stop()) throw Stopped{};
      // The robot separates the streams decimation limits (0 when unkeyed).
      server.Publish(it->second, m.log_time, m.data, RobotIdOf(m.data));
      ++stats.published;
    });
    stats.truncated = !scan.complete;
  } catch (const Stopped&) {
  }
  stats.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  stats.recorded_s = first ? 0.0 : static_cast<double>(last - t0) * 1e-9;
  return stats;
}

}  // namespace direx::monitor
