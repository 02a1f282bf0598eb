// Conventions shared by every direx binary.
//
//   int main(int argc, char** argv) {
//     direx::Service service("direx-demo-pong", "Answers every ping on `pong`.");
//     service.declare(direx::subscribes<direx::Ping>("ping", direx::Qos::kStream, 0, "requests"));
//     service.declare(direx::publishes<direx::Ping>("pong", direx::Qos::kStream, 0, "answers"));
//     return service.run(argc, argv, [](direx::ServiceContext& ctx) {
//       auto pong = ctx.publisher<direx::Ping>("pong");
//       auto ping = ctx.subscriber<direx::Ping>("ping", [&](const direx::Ping& p, auto&) {
//         pong->publish(p);
//       });
//       ctx.set_state(direx::Health::READY);
//       ctx.wait_for_stop();
//       return 0;
//     });
//   }
//
// Every service gets: --help; --spec FILE (protobuf text format, see
// idl/experiment.proto); repeated --set path=value overrides; --describe (its
// topics, types and QoS as JSON, without starting anything); --print-spec;
// --log-level; logging through spdlog on stderr; SIGINT/SIGTERM → the body's
// wait_for_stop() returns and the participant is deleted, so peers see the
// exit at once; a health heartbeat (topic `health`, 1 Hz) with the service's
// counters; and the latched `schema` topic with the FileDescriptorSet of every
// message it uses. Exit codes: 0 success, 1 runtime failure, 2 bad input.
#pragma once

#include <google/protobuf/descriptor.pb.h>
#include <spdlog/logger.h>

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "direx/idl/experiment.pb.h"
#include "direx/idl/health.pb.h"
#include "services/runtime/bus.h"
#include "services/runtime/counters.h"
#include "services/runtime/topic.h"

namespace direx {

// One row of a service's topic table.
struct TopicDecl {
  TopicSpec spec;
  bool publishes = false;  // false: subscribes
  double rate_hz = 0;      // nominal rate; 0 = event-driven
  std::string description;
  // A subscription that may have no publisher in a run (the recorder's); the
  // launcher's wiring check refuses a run where a non-optional one has none.
  bool optional = false;
};

template <class Msg>
TopicDecl publishes(std::string name, Qos qos, double rate_hz, std::string description,
                    bool exclusive_ownership = false) {
  return {topic_of<Msg>(std::move(name), qos, exclusive_ownership), true, rate_hz,
          std::move(description)};
}

template <class Msg>
TopicDecl subscribes(std::string name, Qos qos, double rate_hz, std::string description,
                     bool exclusive_ownership = false) {
  return {topic_of<Msg>(std::move(name), qos, exclusive_ownership), false, rate_hz,
          std::move(description)};
}

// What a running service body sees.
class ServiceContext {
 public:
  ServiceContext(std::string name, ExperimentSpec spec, std::unique_ptr<Bus> bus,
                 std::shared_ptr<spdlog::logger> log, const std::vector<TopicDecl>* topics);
  ~ServiceContext();

  const std::string& name() const { return name_; }
  const ExperimentSpec& spec() const { return spec_; }
  Bus& bus() { return *bus_; }
  Counters& counters() { return counters_; }
  spdlog::logger& log() { return *log_; }

  // The declared topic of that name; throws std::logic_error if undeclared,
  // so that the topic table cannot drift from what the service does.
  const TopicDecl& topic(const std::string& name) const;

  template <class Msg>
  std::unique_ptr<Publisher<Msg>> publisher(const std::string& topic_name,
                                            const WriterOptions& options = {}) {
    return std::make_unique<Publisher<Msg>>(*bus_, checked<Msg>(topic_name, true), options);
  }

  template <class Msg>
  std::unique_ptr<Subscriber<Msg>> subscriber(const std::string& topic_name,
                                              typename Subscriber<Msg>::Callback on_message) {
    return std::make_unique<Subscriber<Msg>>(*bus_, checked<Msg>(topic_name, false),
                                             std::move(on_message), &counters_);
  }

  bool stop_requested() const { return stop_.load(); }
  void request_stop();
  // Blocks until a stop is requested (signal or request_stop) or the timeout
  // passes; returns stop_requested().
  bool wait_for_stop(std::chrono::milliseconds timeout = std::chrono::hours(24 * 365));

  // Health reported in the heartbeat.
  void set_state(Health::State state, const std::string& detail = "");
  Health health_snapshot();

 private:
  template <class Msg>
  const TopicSpec& checked(const std::string& topic_name, bool publishing) const {
    const TopicDecl& decl = topic(topic_name);
    if (decl.spec.type != Msg::descriptor()->full_name() || decl.publishes != publishing) {
      throw std::logic_error("topic '" + topic_name + "' is declared as " +
                             (decl.publishes ? "published " : "subscribed ") + decl.spec.type);
    }
    return decl.spec;
  }
  void heartbeat_loop();

  std::string name_;
  ExperimentSpec spec_;
  std::unique_ptr<Bus> bus_;
  std::shared_ptr<spdlog::logger> log_;
  const std::vector<TopicDecl>* topics_;
  Counters counters_;
  std::atomic<bool> stop_{false};
  std::mutex stop_mutex_;
  std::condition_variable stop_cv_;
  std::mutex health_mutex_;
  Health health_;
  std::atomic<bool> state_changed_{false};
  std::chrono::steady_clock::time_point started_;
  std::thread heartbeat_;
};

class Service {
 public:
  using Body = std::function<int(ServiceContext&)>;

  Service(std::string name, std::string description);

  // Service-specific options are added here before run().
  CLI::App& cli() { return app_; }
  void declare(TopicDecl topic);
  // Topics that depend on the resolved spec (e.g. `motors` only when the
  // controller drives): added after the spec is loaded, before --describe.
  using SpecTopics = std::function<std::vector<TopicDecl>(const ExperimentSpec&)>;
  void declare_for_spec(SpecTopics topics) { spec_topics_.push_back(std::move(topics)); }
  // The table so far (after run() has resolved the spec: all of it).
  const std::vector<TopicDecl>& topics() const { return topics_; }
  // Runs after the spec is resolved, before anything starts: a check that
  // throws (e.g. std::invalid_argument naming the field) is a bad-input error,
  // exit code 2.
  void check_spec(std::function<void(const ExperimentSpec&)> check) {
    checks_.push_back(std::move(check));
  }

  // Parses the command line, resolves the spec, and runs `body` with a DDS
  // bus on the spec's domain. Returns the process exit code.
  int run(int argc, char** argv, const Body& body);

  // Marks the service as running one component of kind `kind` ("sim"); a
  // time driver starts its run (the launcher's start barrier). Both go into
  // --describe.
  void set_component(std::string kind, bool drives_time) {
    component_ = std::move(kind);
    drives_time_ = drives_time;
  }

  // The --describe JSON (also used by the launcher's wiring check).
  std::string describe_json() const;

  // A tool that watches every topic (topic list/echo/hz, the recorder): with a
  // discovery server it joins as a super-client, so that it learns of
  // endpoints that match none of its own.
  void observe_all_topics() { observe_all_ = true; }

 private:
  std::string name_;
  CLI::App app_;
  std::vector<TopicDecl> topics_;
  std::vector<std::function<void(const ExperimentSpec&)>> checks_;
  std::vector<SpecTopics> spec_topics_;
  std::string component_;
  bool drives_time_ = false;
  bool observe_all_ = false;
  bool wait_for_observer_ = false;  // --wait-for-observer
  std::string spec_path_;
  std::vector<std::string> overrides_;
  bool describe_ = false;
  bool print_spec_ = false;
  std::string log_level_;
  int domain_ = -1;
};

// Appends `endpoints` to `health` (what the launcher's start barrier reads).
void add_endpoints(const std::vector<LocalEndpoint>& endpoints, Health& health);

// Every message descriptor file that `types` need, dependencies first.
google::protobuf::FileDescriptorSet descriptor_set_of(const std::vector<std::string>& types);

}  // namespace direx
