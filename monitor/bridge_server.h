// A server of the Foxglove WebSocket protocol (`foxglove.websocket.v1`, the
// open specification that Foxglove Studio and Lichtblick speak) and of the
// static files of the live view page, on one port.
//
// What it speaks (spec: docs/liveview.md):
//   server -> client  JSON  serverInfo, advertise, status, parameterValues
//                     binary 0x01 message data: u32 subscription id, u64 log
//                     time (ns), payload, little endian
//   client -> server  JSON  subscribe, unsubscribe, advertise, unadvertise,
//                     getParameters, setParameters, subscribeParameterUpdates,
//                     unsubscribeParameterUpdates
//                     binary 0x01 client message data: u32 channel id, payload
// Plain HTTP GETs on the same port serve the files of `static_dir`.
//
// Back-pressure: Publish() never waits for a client. Each client has a bounded
// queue; when it is full the oldest message is dropped and counted for that
// client, and the queue is written only while the socket's own buffer stays
// below a high-water mark. A slow browser so loses messages, never slows the
// run. Decimation (`max_rate_hz`) keeps a viewer's share of the machine
// small: each client gets at most that many messages per second of a channel
// and key (robot), in bursts of up to a second's worth (a token bucket), and
// the rest is counted as decimated, never queued.
//
// Threads: one server thread runs the sockets; Publish(), AddChannel() and
// SendStatus() may be called from any thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace direx::monitor {

struct BridgeServerOptions {
  std::string address = "127.0.0.1";  // bind address; localhost unless told otherwise
  std::uint16_t port = 8765;          // 0 = any free port (see BridgeServer::port())
  std::string name = "direx-monitor bridge";
  std::string static_dir;  // files served over HTTP; empty = none
  // Per client: at most this many messages wait to be written (about 2 s
  // of a 100 Hz run's streams; a viewer wants fresh data more than old).
  std::size_t client_queue_messages = 1024;
  // Per client: no more is handed to the socket while it buffers this much.
  std::size_t client_high_water_bytes = 4 << 20;
  // Per client, channel and key: at most this many messages per second of
  // wall time (0 = every message).
  double max_rate_hz = 0;
  // Per client: a message waits up to this long, so that what arrives
  // meanwhile goes out in the same socket write (0 = at once). A viewer then
  // wakes tens of times a second, not once per message.
  int flush_interval_ms = 0;
  // Metadata sent in serverInfo (e.g. the run's partition).
  std::map<std::string, std::string> metadata;
};

// A channel as the server advertises it.
struct ChannelAdvertisement {
  std::string topic;
  std::string encoding = "protobuf";
  std::string schema_name;  // protobuf full name
  std::string schema;       // raw serialized FileDescriptorSet (sent base64)
  std::string schema_encoding = "protobuf";
};

// A message a client published on one of its advertised channels.
struct ClientPublication {
  std::uint64_t client = 0;  // the server's id of the client
  std::string topic;
  std::string encoding;
  std::string schema_name;
  std::string_view payload;
};

// A parameter of the protocol's `parameters` capability (numbers only).
struct Parameter {
  std::string name;
  double value = 0;
};

// The `parameters` capability, answered by its owner (e.g. the bridge, which
// asks the run's controller). Both may be called on the server thread.
struct ParameterHandlers {
  // The parameters and their values in force now (a getParameters).
  std::function<std::vector<Parameter>()> get;
  // Called once per change asked in a setParameters: `done` (from any
  // thread, once) with an empty error and the value in force after it, or
  // with the reason it was refused and the value still in force (nullopt
  // when unknown).
  using Done = std::function<void(const std::string& error, std::optional<double> in_force)>;
  std::function<void(const Parameter& asked, Done done)> set;
};
struct ClientStats {
  std::uint64_t id = 0;
  std::string remote;
  std::size_t subscriptions = 0;
  std::uint64_t sent = 0;       // messages handed to the socket
  std::uint64_t dropped = 0;    // messages dropped because the client was slow
  std::uint64_t decimated = 0;  // messages left out by max_rate_hz
  std::size_t queued = 0;
};

struct BridgeServerStats {
  std::size_t clients = 0;
  std::uint64_t published = 0;  // Publish() calls
  std::uint64_t sent = 0;       // all clients
  std::uint64_t dropped = 0;    // all clients
  std::uint64_t decimated = 0;  // all clients
  std::uint64_t http_requests = 0;
  std::uint64_t client_messages = 0;  // client publications delivered
  std::uint64_t bad_client_messages = 0;
  std::vector<ClientStats> per_client;
};

class BridgeServer {
 public:
  // Binds and starts the server thread. Throws std::runtime_error naming the
  // address and port when it cannot listen.
  explicit BridgeServer(BridgeServerOptions options);
  ~BridgeServer();
  BridgeServer(const BridgeServer&) = delete;
  BridgeServer& operator=(const BridgeServer&) = delete;

  // The bound port (the chosen one when the options asked for 0).
  std::uint16_t port() const { return port_; }

  // Adds a channel and advertises it to every connected client; returns its id.
  std::uint32_t AddChannel(const ChannelAdvertisement& channel);
  // The channel ids so far, by topic.
  std::map<std::string, std::uint32_t> channels() const;
  // True when some client subscribes to the channel (callers may skip work).
  bool HasSubscribers(std::uint32_t channel) const;
  std::size_t subscriptions() const;

  // Queues the message for every client subscribed to `channel`; never blocks
  // on a client. `key` (the robot of a keyed topic) separates the streams
  // that max_rate_hz decimates.
  void Publish(std::uint32_t channel, std::uint64_t log_time_ns, std::string_view payload,
               std::uint32_t key = 0);

  // An info (0), warning (1) or error (2) status to every client, or to one.
  void SendStatus(int level, const std::string& message, std::uint64_t client = 0);

  // Handlers; set before clients connect (called on the server thread).
  void OnClientPublication(std::function<void(const ClientPublication&)> handler);
  // Announces the `parameters` and `parametersSubscribe` capabilities,
  // answered by `handlers`. After a setParameters, once every change is
  // done, the client gets an error status (id = the request's) per refused
  // change and then the parameterValues of the names it set, as the
  // protocol asks.
  void SetParameterHandlers(ParameterHandlers handlers);
  // A parameter's value in force changed (whoever changed it): clients that
  // subscribed to its updates get a parameterValues when it differs from the
  // last one they were told.
  void UpdateParameter(const Parameter& parameter);

  BridgeServerStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::uint16_t port_ = 0;
};

// Standard base64 (RFC 4648, with padding), as the protocol's schemas need.
std::string Base64Encode(std::string_view bytes);

}  // namespace direx::monitor
