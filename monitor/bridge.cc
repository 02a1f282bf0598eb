#include "monitor/bridge.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/dynamic_message.h>

#include <algorithm>
#include <chrono>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "direx/idl/controller.pb.h"
#include "direx/idl/parameter.pb.h"
#include "direx/idl/schema.pb.h"
#include "monitor/mcap_reader.h"
#include "monitor/proto_schema.h"
#include "monitor/replay.h"
#include "services/controller/runtime_parameters.h"
#include "services/runtime/core_topics.h"

namespace direx::monitor {

namespace {

const google::protobuf::Descriptor* LinkedType(const std::string& type) {
  return google::protobuf::DescriptorPool::generated_pool()->FindMessageTypeByName(type);
}

// The protocol's name of a controller runtime parameter.
constexpr std::string_view kControllerPrefix = "controller.";

std::string RuntimeParameterNames() {
  std::string names;
  for (const char* n : controller::kRuntimeParameters)
    names += (names.empty() ? "" : ", ") + std::string(kControllerPrefix) + n;
  return names;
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
  // The protocol's parameters are the controller's, through the bus.
  if (writers_.count("parameters") && Wanted("controller_state") && Wanted("parameter_replies")) {
    next_request_ =
        static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                       std::chrono::system_clock::now().time_since_epoch())
                                       .count());
    ParameterHandlers h;
    h.get = [this] { return ParametersInForce(); };
    h.set = [this](const Parameter& p, ParameterHandlers::Done done) {
      SetParameter(p, std::move(done));
    };
    server_.SetParameterHandlers(std::move(h));
  }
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
  for (const TopicSpec& spec : observed_core_topics(options_.topics)) pending_[spec.name] = spec;
  SubscribePending();
  loop_ = std::thread([this] {
    while (!stop_) {
      {
        std::unique_lock<std::mutex> lock(loop_mutex_);
        loop_cv_.wait_for(lock, std::chrono::milliseconds(200), [this] { return wake_ || stop_; });
        wake_ = false;
      }
      if (!stop_) SubscribePending();
      ExpireParameterRequests();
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
  server_.SetParameterHandlers({});
  {
    std::lock_guard<std::mutex> lock(mutex_);
    readers_.clear();
    schema_reader_.reset();
    writers_.clear();
  }
  // What the controller did not answer yet is answered now.
  std::map<std::uint64_t, AskedParameter> left;
  {
    std::lock_guard<std::mutex> lock(asked_mutex_);
    left.swap(asked_);
  }
  for (auto& [id, a] : left) a.done("controller." + a.name + ": the bridge stops", std::nullopt);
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
    pending_[e.topic] = observed_topic(e);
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
      std::string schema = SchemaOf(spec.type, announced_);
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
    const bool state = spec.name == "controller_state", replies = spec.name == "parameter_replies";
    ReaderOptions reading;
    if (spec.qos == Qos::kStream) reading.max_rate_hz = options_.max_rate_hz;
    auto reader = bus_.create_reader(
        spec,
        [this, channel, keyed, state, replies](const RawSample& s) {
          ++received_;
          if (state && s.valid) {
            std::lock_guard<std::mutex> lock(state_mutex_);
            last_state_[RobotIdOf(s.payload)].assign(s.payload.data(), s.payload.size());
          }
          if (replies && s.valid) OnParameterReply(s);
          // Reception time, as the recorder logs it (monitor/recorder.h).
          server_.Publish(channel, static_cast<std::uint64_t>(s.info.reception_time_ns), s.payload,
                          keyed ? RobotIdOf(s.payload) : 0);
        },
        reading);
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

std::vector<Parameter> Bridge::ParametersInForce() {
  std::string payload;
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    if (last_state_.empty()) return {};
    payload = last_state_.begin()->second;  // the lowest robot
  }
  ControllerState state;
  if (!state.ParseFromString(payload)) return {};
  return {{std::string(kControllerPrefix) + "eps_c", state.eps_c()},
          {std::string(kControllerPrefix) + "eps_a", state.eps_a()},
          {std::string(kControllerPrefix) + "noise.strength", state.noise_strength()}};
}

void Bridge::SetParameter(const Parameter& asked, ParameterHandlers::Done done) {
  // Only the component is the bridge's to know; the name and the value are
  // the controller's to check.
  if (asked.name.rfind(kControllerPrefix, 0) != 0) {
    return done("parameter '" + asked.name + "': the bridge has the controller's runtime " +
                    "parameters only (" + RuntimeParameterNames() + ")",
                std::nullopt);
  }
  ParameterRequest request;
  request.set_all_robots(true);
  request.set_component("controller");
  request.set_name(asked.name.substr(kControllerPrefix.size()));
  request.set_value(asked.value);
  request.set_source("foxglove");
  AskedParameter a;
  a.name = request.name();
  a.deadline = std::chrono::steady_clock::now() +
               std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                   std::chrono::duration<double>(options_.parameter_timeout_s));
  a.done = std::move(done);
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    for (const auto& [robot, payload] : last_state_) a.robots.insert(robot);
  }
  {
    std::lock_guard<std::mutex> lock(asked_mutex_);
    request.set_request_id(++next_request_);
    asked_[request.request_id()] = std::move(a);
  }
  ++parameter_requests_;
  bool ok = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto w = writers_.find("parameters");
    ok = w != writers_.end() && w->second->write_serialized(request.SerializeAsString(), 0);
  }
  if (ok) return;
  ParameterHandlers::Done failed;
  {
    std::lock_guard<std::mutex> lock(asked_mutex_);
    const auto it = asked_.find(request.request_id());
    if (it == asked_.end()) return;
    failed = std::move(it->second.done);
    asked_.erase(it);
  }
  failed("controller." + request.name() + ": the bus refused the request", std::nullopt);
}

namespace {

// The answer to a setParameters from the controller's replies: accepted by
// every robot, or the refusals, robot by robot.
std::string Refusals(const std::map<std::uint32_t, std::pair<bool, std::string>>& replies) {
  std::string why;
  for (const auto& [robot, r] : replies) {
    if (r.first) continue;
    why += (why.empty() ? "" : "; ") +
           (replies.size() > 1 ? "robot " + std::to_string(robot) + ": " : std::string()) +
           r.second;
  }
  return why;
}

}  // namespace

void Bridge::OnParameterReply(const RawSample& s) {
  ParameterReply reply;
  if (!reply.ParseFromArray(s.payload.data(), static_cast<int>(s.payload.size())) ||
      reply.component() != "controller") {
    return;
  }
  // Whoever asked: clients that follow the parameter see the value in force.
  bool lowest = true;
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    lowest = last_state_.empty() || last_state_.begin()->first >= reply.robot_id();
  }
  if (reply.accepted() && lowest) {
    server_.UpdateParameter({std::string(kControllerPrefix) + reply.name(), reply.current()});
  }
  ParameterHandlers::Done done;
  std::string why;
  std::optional<double> in_force;
  {
    std::lock_guard<std::mutex> lock(asked_mutex_);
    const auto it = asked_.find(reply.request_id());
    if (it == asked_.end()) return;  // another client's, or answered already
    AskedParameter& a = it->second;
    a.replies[reply.robot_id()] = {reply.accepted(), reply.message()};
    if (!a.in_force || reply.robot_id() <= a.replies.begin()->first) a.in_force = reply.current();
    for (std::uint32_t robot : a.robots) {
      if (!a.replies.count(robot)) return;  // more to come
    }
    if (a.robots.empty()) return;  // no robot known: the timeout answers
    done = std::move(a.done);
    why = Refusals(a.replies);
    in_force = a.in_force;
    asked_.erase(it);
  }
  done(why, in_force);
}

void Bridge::ExpireParameterRequests() {
  const auto now = std::chrono::steady_clock::now();
  std::vector<std::pair<ParameterHandlers::Done, std::pair<std::string, std::optional<double>>>>
      expired;
  {
    std::lock_guard<std::mutex> lock(asked_mutex_);
    for (auto it = asked_.begin(); it != asked_.end();) {
      AskedParameter& a = it->second;
      if (now < a.deadline) {
        ++it;
        continue;
      }
      std::ostringstream timeout;
      timeout << options_.parameter_timeout_s;
      std::string why = Refusals(a.replies);
      if (a.replies.empty()) {
        why = "controller." + a.name + ": no controller answered within " + timeout.str() + " s";
        ++parameter_timeouts_;
      } else {
        std::string silent;
        for (std::uint32_t robot : a.robots) {
          if (!a.replies.count(robot))
            silent += (silent.empty() ? "" : ", ") + std::to_string(robot);
        }
        if (!silent.empty()) {
          why += (why.empty() ? "" : "; ") + ("controller." + a.name + ": no reply for robot " +
                                              silent + " within " + timeout.str() + " s");
          ++parameter_timeouts_;
        }
      }
      expired.push_back({std::move(a.done), {why, a.in_force}});
      it = asked_.erase(it);
    }
  }
  for (auto& [done, result] : expired) done(result.first, result.second);
}

BridgeStats Bridge::stats() const {
  BridgeStats s;
  s.received = received_;
  s.forwarded = forwarded_;
  s.refused = refused_;
  s.parameter_requests = parameter_requests_;
  s.parameter_timeouts = parameter_timeouts_;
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
