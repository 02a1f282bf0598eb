#include "services/runtime/service.h"

#include <google/protobuf/descriptor.h>
#include <pthread.h>
#include <signal.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <set>
#include <tuple>

#include "direx/idl/schema.pb.h"
#include "services/runtime/dds_bus.h"
#include "services/runtime/describe.h"
#include "services/runtime/security.h"
#include "services/runtime/spec.h"

#ifndef DIREX_VERSION
#define DIREX_VERSION "0.0.0"
#endif

namespace direx {
namespace {

std::string host_name() {
  char buffer[256] = {0};
  gethostname(buffer, sizeof(buffer) - 1);
  return buffer;
}

// Every service publishes these two besides its own topics.
std::vector<TopicDecl> builtin_topics() {
  return {publishes<Health>("health", Qos::kStream, 1.0, "heartbeat with state and counters"),
          publishes<SchemaAnnouncement>("schema", Qos::kLatched, 0,
                                        "FileDescriptorSet of every message this service uses")};
}

// Signals are blocked in every thread (set before any thread starts) and
// taken by one waiter thread, so a stop is an ordinary condition, not an
// async-signal-context hazard.
class SignalWaiter {
 public:
  SignalWaiter() {
    sigemptyset(&set_);
    sigaddset(&set_, SIGINT);
    sigaddset(&set_, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &set_, nullptr);
  }
  ~SignalWaiter() { stop(); }
  // Ends the waiter thread; after it, no signal reaches the context.
  void stop() {
    if (thread_.joinable()) {
      done_ = true;
      pthread_kill(thread_.native_handle(), SIGTERM);
      thread_.join();
    }
  }
  void start(ServiceContext* ctx) {
    thread_ = std::thread([this, ctx] {
      int signal = 0;
      while (sigwait(&set_, &signal) == 0) {
        if (done_) return;
        ctx->log().info("received {}, stopping", signal == SIGINT ? "SIGINT" : "SIGTERM");
        ctx->request_stop();
      }
    });
  }

 private:
  sigset_t set_;
  std::atomic<bool> done_{false};
  std::thread thread_;
};

spdlog::level::level_enum parse_level(const std::string& name) {
  const auto level = spdlog::level::from_str(name);
  if (level == spdlog::level::off && name != "off") {
    throw SpecError("log level '" + name + "' is not one of trace, debug, info, warn, error, off");
  }
  return level;
}

}  // namespace

google::protobuf::FileDescriptorSet descriptor_set_of(const std::vector<std::string>& types) {
  google::protobuf::FileDescriptorSet set;
  std::set<std::string> added;
  std::function<void(const google::protobuf::FileDescriptor*)> add =
      [&](const google::protobuf::FileDescriptor* file) {
        if (!added.insert(file->name()).second) return;
        for (int i = 0; i < file->dependency_count(); ++i) add(file->dependency(i));
        file->CopyTo(set.add_file());
      };
  for (const auto& type : types) {
    const auto* descriptor =
        google::protobuf::DescriptorPool::generated_pool()->FindMessageTypeByName(type);
    if (descriptor != nullptr) add(descriptor->file());
  }
  return set;
}

ServiceContext::ServiceContext(std::string name, ExperimentSpec spec, std::unique_ptr<Bus> bus,
                               std::shared_ptr<spdlog::logger> log,
                               const std::vector<TopicDecl>* topics)
    : name_(std::move(name)),
      spec_(std::move(spec)),
      bus_(std::move(bus)),
      log_(std::move(log)),
      topics_(topics),
      started_(std::chrono::steady_clock::now()) {
  health_.set_service(name_);
  health_.set_host(host_name());
  health_.set_pid(static_cast<uint32_t>(getpid()));
  health_.set_instance(name_ + "@" + health_.host() + ":" + std::to_string(health_.pid()));
  health_.set_version(DIREX_VERSION);
  health_.set_state(Health::STARTING);
  heartbeat_ = std::thread([this] { heartbeat_loop(); });
}

ServiceContext::~ServiceContext() {
  request_stop();
  if (heartbeat_.joinable()) heartbeat_.join();
}

const TopicDecl& ServiceContext::topic(const std::string& topic_name) const {
  for (const auto& decl : *topics_) {
    if (decl.spec.name == topic_name) return decl;
  }
  throw std::logic_error("service " + name_ + " uses topic '" + topic_name +
                         "' without declaring it");
}

void ServiceContext::request_stop() {
  {
    std::lock_guard<std::mutex> lock(stop_mutex_);
    stop_ = true;
  }
  stop_cv_.notify_all();
}

bool ServiceContext::wait_for_stop(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(stop_mutex_);
  stop_cv_.wait_for(lock, timeout, [&] { return stop_.load(); });
  return stop_;
}

void ServiceContext::set_state(Health::State state, const std::string& detail) {
  std::lock_guard<std::mutex> lock(health_mutex_);
  if (state != health_.state()) {
    log_->info("state {}{}{}", Health::State_Name(state), detail.empty() ? "" : ": ", detail);
  }
  health_.set_state(state);
  health_.set_detail(detail);
  state_changed_ = true;  // the heartbeat goes out within 20 ms, not at the next second
}

Health ServiceContext::health_snapshot() {
  std::lock_guard<std::mutex> lock(health_mutex_);
  Health h = health_;
  h.set_uptime_s(
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count());
  h.set_publish_time_ns(static_cast<uint64_t>(wall_time_ns()));
  for (const auto& [name, value] : counters_.snapshot()) (*h.mutable_counters())[name] = value;
  return h;
}

void ServiceContext::heartbeat_loop() {
  const TopicDecl& health_decl = topic("health");
  const TopicDecl& schema_decl = topic("schema");
  Publisher<Health> health(*bus_, health_decl.spec);
  Publisher<SchemaAnnouncement> schema(*bus_, schema_decl.spec);
  SchemaAnnouncement announcement;
  announcement.set_service(name_);
  announcement.set_instance(health_.instance());
  std::vector<std::string> types;
  for (const auto& decl : *topics_) {
    auto* t = announcement.add_topics();
    t->set_topic(decl.spec.name);
    t->set_type(decl.spec.type);
    t->set_qos(std::string(to_string(decl.spec.qos)));
    t->set_keyed(decl.spec.keyed);
    types.push_back(decl.spec.type);
  }
  *announcement.mutable_files() = descriptor_set_of(types);
  schema.publish(announcement);
  // A heartbeat every second, and at once when the state changes or an
  // endpoint matches or loses a peer: the launcher waits on these.
  uint64_t sequence = 0;
  std::vector<LocalEndpoint> endpoints;
  auto last = std::chrono::steady_clock::now();
  do {
    std::vector<LocalEndpoint> now = bus_->local_endpoints();
    std::sort(now.begin(), now.end(), [](const LocalEndpoint& a, const LocalEndpoint& b) {
      return std::tie(a.topic, a.is_writer, a.matched) < std::tie(b.topic, b.is_writer, b.matched);
    });
    const bool changed = now.size() != endpoints.size() ||
                         !std::equal(now.begin(), now.end(), endpoints.begin(),
                                     [](const LocalEndpoint& a, const LocalEndpoint& b) {
                                       return a.topic == b.topic && a.is_writer == b.is_writer &&
                                              a.matched == b.matched;
                                     });
    const bool state_changed = state_changed_.exchange(false);
    if (sequence == 0 || changed || state_changed ||
        std::chrono::steady_clock::now() - last >= std::chrono::seconds(1)) {
      endpoints = std::move(now);
      Health h = health_snapshot();
      h.set_sequence(++sequence);
      add_endpoints(endpoints, h);
      health.publish(h);
      last = std::chrono::steady_clock::now();
    }
  } while (!wait_for_stop(std::chrono::milliseconds(20)));
  Health h = health_snapshot();
  h.set_state(Health::STOPPING);
  h.set_sequence(++sequence);
  health.publish(h);
  // The last heartbeat holds the final counters (the sim's `steps` become
  // services.json's sim_steps): let the launcher have it before the participant goes.
  health.writer().wait_for_acknowledgments(std::chrono::seconds(2));
}

void add_endpoints(const std::vector<LocalEndpoint>& endpoints, Health& health) {
  for (const LocalEndpoint& e : endpoints) {
    EndpointMatch* m = health.add_endpoints();
    m->set_topic(e.topic);
    m->set_writer(e.is_writer);
    m->set_matched(static_cast<uint32_t>(e.matched));
  }
}

Service::Service(std::string name, std::string description)
    : name_(std::move(name)), app_(std::move(description), name_) {
  app_.add_option("--spec", spec_path_,
                  "Experiment spec (protobuf text format, idl/experiment.proto)")
      ->check(CLI::ExistingFile);
  app_.add_option("--set", overrides_,
                  "Override a spec field: path=value (repeatable), "
                  "e.g. --set controller.eps_c=0.2 --set robots[0].kind=HEXAPOD");
  app_.add_option("--domain", domain_, "DDS domain id (same as --set domain_id=N)")
      ->check(CLI::Range(0, 232));
  app_.add_option("--log-level", log_level_,
                  "trace, debug, info, warn, error (default: spec log_level)");
  app_.add_flag("--describe", describe_,
                "Print this service's topics, types and QoS as JSON and exit");
  app_.add_flag("--print-spec", print_spec_, "Print the resolved spec (protobuf text) and exit");
  app_.add_flag("--wait-for-observer", wait_for_observer_,
                "Before running, wait (up to 10 s) until a reader of this service's health has "
                "matched, so that all its heartbeats, the last one with the final counters too, "
                "reach it (the launcher passes it to direx-node, whose short runs end before "
                "discovery would)");
  app_.set_version_flag("--version", DIREX_VERSION);
  for (auto& decl : builtin_topics()) topics_.push_back(std::move(decl));
}

void Service::declare(TopicDecl topic) { topics_.push_back(std::move(topic)); }

std::string Service::describe_json() const {
  nlohmann::json topics = nlohmann::json::array();
  for (const auto& decl : topics_) {
    topics.push_back({{"topic", decl.spec.name},
                      {"type", decl.spec.type},
                      {"direction", decl.publishes ? "publish" : "subscribe"},
                      {"qos", to_string(decl.spec.qos)},
                      {"keyed", decl.spec.keyed},
                      {"exclusive_ownership", decl.spec.exclusive_ownership},
                      {"rate_hz", decl.rate_hz},
                      {"optional", decl.optional},
                      {"description", decl.description}});
  }
  nlohmann::json extra = nlohmann::json::object();
  if (!component_.empty()) extra = {{"component", component_}, {"drives_time", drives_time_}};
  return direx::describe_json(name_, topics, extra);
}

int Service::run(int argc, char** argv, const Body& body) {
  // Before any thread exists, so every thread inherits the blocked mask.
  SignalWaiter signals;
  try {
    app_.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app_.exit(e);
    return code == 0 ? 0 : 2;
  }
  ExperimentSpec spec;
  spdlog::level::level_enum level = spdlog::level::info;
  try {
    if (domain_ >= 0) overrides_.push_back("domain_id=" + std::to_string(domain_));
    spec = load_spec(spec_path_, overrides_);
    level = parse_level(log_level_.empty() ? spec.log_level() : log_level_);
    for (const auto& check : checks_) check(spec);
    for (const auto& topics : spec_topics_) {
      for (TopicDecl& decl : topics(spec)) topics_.push_back(std::move(decl));
    }
  } catch (const std::exception& e) {
    std::cerr << name_ << ": error: " << e.what() << std::endl;
    return 2;
  }
  // The table for this spec: the launcher describes with the run's spec.
  if (describe_) {
    std::cout << describe_json() << std::endl;
    return 0;
  }
  if (print_spec_) {
    std::cout << to_text(spec);
    return 0;
  }

  auto log = spdlog::stderr_color_mt(name_);
  log->set_level(level);
  log->set_pattern("[%H:%M:%S.%e] [%n] [%^%l%$] %v");

  std::unique_ptr<ServiceContext> ctx;
  try {
    DdsOptions options;
    options.domain_id = spec.domain_id();
    options.partition = spec.partition();
    options.network = spec.network();
    options.security = resolved_security(spec.security(), name_);
    check_security_partition(options.security, spec.partition());
    options.super_client = observe_all_;
    options.participant_name = name_ + "@" + host_name() + ":" + std::to_string(getpid());
    ctx = std::make_unique<ServiceContext>(name_, spec, make_dds_bus(options), log, &topics_);
  } catch (const std::invalid_argument& e) {
    log->error("{}", e.what());
    return 2;
  } catch (const std::exception& e) {
    log->error("cannot start: {}", e.what());
    return 1;
  }
  signals.start(ctx.get());
  log->info("started on domain {}{}", spec.domain_id(),
            spec.partition().empty() ? "" : ", partition " + spec.partition());
  if (wait_for_observer_) {
    auto observed = [&] {
      for (const LocalEndpoint& e : ctx->bus().local_endpoints())
        if (e.topic == "health" && e.is_writer && e.matched > 0) return true;
      return false;
    };
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
    while (!observed() && std::chrono::steady_clock::now() < deadline)
      if (ctx->wait_for_stop(std::chrono::milliseconds(5))) break;
    if (!observed()) log->warn("no reader of health matched within 10 s; running unobserved");
  }
  int code = 0;
  try {
    code = body(*ctx);
  } catch (const std::exception& e) {
    log->error("failed: {}", e.what());
    code = 1;
  }
  ctx->set_state(Health::STOPPING);
  // The waiter thread holds ctx: it must be gone first (ThreadSanitizer saw
  // it notify the stop condition while ~ServiceContext destroyed it).
  signals.stop();
  ctx.reset();  // deletes the participant: peers learn of the exit at once
  log->info("stopped (exit {})", code);
  spdlog::drop(name_);
  return code;
}

}  // namespace direx
