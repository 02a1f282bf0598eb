// The live view bridge: puts a run's topics on a BridgeServer (Foxglove
// WebSocket protocol, monitor/bridge_server.h), and puts what clients publish
// (pause/step/resume on `sim_control`, a primitive on `options`, a runtime
// parameter on `parameters`) back on the bus. Or, without a run, replays a recording into the
// server with its timing.
//
// The protocol's own `parameters` capability (what Foxglove Studio's parameter
// panel speaks) is the controller's runtime parameters, by the name
// "controller." + field path ("controller.eps_c"): a getParameters answers the
// values in force from the last `controller_state` of the lowest robot; a
// setParameters goes as a ParameterRequest for all robots on `parameters`,
// and the controller's replies on `parameter_replies` (its range check, the
// spec's) answer it: refused with the controller's reasons, or accepted with
// the value in force. Every accepted reply, whoever asked, updates the
// clients that subscribed to parameter updates.
//
// Like the recorder (monitor/recorder.h), the bridge subscribes to every core
// topic at once and to any other topic once discovery shows a writer and its
// type is known (linked in, or announced on `schema`). Bus callbacks only
// queue into the server, which drops for a slow client: the run never waits
// for a browser.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "monitor/bridge_server.h"
#include "services/runtime/bus.h"

namespace direx::monitor {

struct BridgeOptions {
  std::vector<std::string> topics;  // streamed topics; empty = every topic
  // Topics that clients may publish on (core topics, carried as their type).
  std::vector<std::string> client_topics = {"sim_control", "options", "parameters"};
  // A setParameters waits this long for the controller's replies (one per
  // robot seen on controller_state).
  double parameter_timeout_s = 3;
  // Streams (Qos::kStream) are read at most this often per writer and robot
  // (ReaderOptions::max_rate_hz): the run's writers skip the rest for the
  // bridge. 0: every sample. The server's per-client max_rate_hz can only
  // thin this further.
  double max_rate_hz = 0;
};

struct BridgeStats {
  std::uint64_t received = 0;            // samples from the bus
  std::uint64_t forwarded = 0;           // client publications written to the bus
  std::uint64_t refused = 0;             // client publications refused (topic, type, bytes)
  std::uint64_t parameter_requests = 0;  // setParameters changes sent on `parameters`
  std::uint64_t parameter_timeouts = 0;  // of them, not answered by every robot in time
  std::size_t topics = 0;                // subscribed topics
};

class Bridge {
 public:
  // `bus` and `server` must outlive the bridge.
  Bridge(Bus& bus, BridgeServer& server, BridgeOptions options);
  ~Bridge();
  Bridge(const Bridge&) = delete;
  Bridge& operator=(const Bridge&) = delete;

  BridgeStats stats() const;

 private:
  void OnEndpoint(const DiscoveredEndpoint& endpoint);
  void SubscribePending();
  void OnPublication(const ClientPublication& p);
  bool Wanted(const std::string& topic) const;
  // The `parameters` capability (see the top of this file).
  std::vector<Parameter> ParametersInForce();
  void SetParameter(const Parameter& asked, ParameterHandlers::Done done);
  void OnParameterReply(const RawSample& s);
  // Answers what the controller left unanswered past the timeout.
  void ExpireParameterRequests();

  Bus& bus_;
  BridgeServer& server_;
  BridgeOptions options_;

  mutable std::mutex mutex_;
  std::map<std::string, TopicSpec> pending_;
  std::set<std::string> subscribed_;
  std::vector<std::unique_ptr<Reader>> readers_;
  std::map<std::string, std::string> announced_;            // type -> FileDescriptorSet
  std::map<std::string, std::unique_ptr<Writer>> writers_;  // client topics
  std::unique_ptr<Reader> schema_reader_;

  std::atomic<std::uint64_t> received_{0}, forwarded_{0}, refused_{0};

  // The last controller_state of each robot, parsed only when asked.
  std::mutex state_mutex_;
  std::map<std::uint32_t, std::string> last_state_;
  struct AskedParameter {
    std::string name;                // "eps_c"
    std::set<std::uint32_t> robots;  // expected to answer (seen on controller_state)
    std::map<std::uint32_t, std::pair<bool, std::string>> replies;  // robot -> accepted, message
    std::optional<double> in_force;                                 // the lowest robot's reply
    std::chrono::steady_clock::time_point deadline;
    ParameterHandlers::Done done;
  };
  std::mutex asked_mutex_;
  std::map<std::uint64_t, AskedParameter> asked_;  // by request id
  std::uint64_t next_request_ = 0;
  std::atomic<std::uint64_t> parameter_requests_{0}, parameter_timeouts_{0};

  struct Hook {
    std::mutex mutex;
    Bridge* bridge = nullptr;
  };
  std::shared_ptr<Hook> hook_;
  std::atomic<bool> stop_{false};
  std::mutex loop_mutex_;
  std::condition_variable loop_cv_;
  bool wake_ = false;
  std::thread loop_;
};

struct BridgeReplayOptions {
  double rate = 1.0;                // 2 = twice as fast as recorded
  std::vector<std::string> topics;  // empty = every topic
  // Wait for a client's subscription before the first message (a viewer
  // opened after the start sees the whole recording).
  bool wait_for_subscriber = false;
};

struct BridgeReplayStats {
  std::uint64_t published = 0;
  std::size_t channels = 0;
  double wall_s = 0;
  double recorded_s = 0;
  bool truncated = false;
};

// Advertises the recording's channels on `server`, then publishes its
// messages at their recorded timing. Throws std::runtime_error naming the file
// when it cannot be read, std::invalid_argument for a rate <= 0.
BridgeReplayStats ReplayToBridge(BridgeServer& server, const std::string& recording_path,
                                 const BridgeReplayOptions& options,
                                 const std::function<bool()>& should_stop);

}  // namespace direx::monitor
