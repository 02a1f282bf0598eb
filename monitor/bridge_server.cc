#include "monitor/bridge_server.h"

#include "services/runtime/rate_gate.h"

// Standalone asio (Debian libasio-dev), not Boost.
#ifndef ASIO_STANDALONE
#define ASIO_STANDALONE
#endif
#include <algorithm>
#include <chrono>
#include <cstring>
#include <deque>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <unordered_map>
#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

namespace direx::monitor {

namespace {

using nlohmann::json;
using WsServer = websocketpp::server<websocketpp::config::asio>;
using Hdl = websocketpp::connection_hdl;

constexpr const char* kSubprotocol = "foxglove.websocket.v1";
constexpr std::uint8_t kMessageData = 0x01;  // server and client binary opcode

void PutU32(char* out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out[i] = static_cast<char>((v >> (8 * i)) & 0xFF);
}
void PutU64(char* out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out[i] = static_cast<char>((v >> (8 * i)) & 0xFF);
}
std::uint32_t GetU32(const char* in) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i)
    v |= static_cast<std::uint32_t>(static_cast<unsigned char>(in[i])) << (8 * i);
  return v;
}

std::string ContentType(const std::string& path) {
  const auto ends = [&](const char* suffix) {
    const std::size_t n = std::strlen(suffix);
    return path.size() >= n && path.compare(path.size() - n, n, suffix) == 0;
  };
  if (ends(".html")) return "text/html; charset=utf-8";
  if (ends(".js") || ends(".mjs")) return "text/javascript; charset=utf-8";
  if (ends(".css")) return "text/css; charset=utf-8";
  if (ends(".json")) return "application/json";
  if (ends(".png")) return "image/png";
  if (ends(".svg")) return "image/svg+xml";
  return "application/octet-stream";
}

}  // namespace

std::string Base64Encode(std::string_view bytes) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const std::uint32_t v = static_cast<unsigned char>(bytes[i]) << 16 |
                            static_cast<unsigned char>(bytes[i + 1]) << 8 |
                            static_cast<unsigned char>(bytes[i + 2]);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i + 1 == bytes.size()) {
    const std::uint32_t v = static_cast<unsigned char>(bytes[i]) << 16;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == bytes.size()) {
    const std::uint32_t v =
        static_cast<unsigned char>(bytes[i]) << 16 | static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

struct BridgeServer::Impl {
  struct ClientChannel {
    std::string topic, encoding, schema_name;
  };
  struct Client {
    std::uint64_t id = 0;
    Hdl hdl;
    std::string remote;
    std::map<std::uint32_t, std::uint32_t> subscription_channel;  // subscription -> channel
    std::map<std::uint32_t, std::uint32_t> channel_subscription;  // channel -> subscription
    std::map<std::uint32_t, ClientChannel> advertised;            // client channels
    std::set<std::string> parameter_updates;                      // subscribeParameterUpdates
    std::map<std::string, double> told;                           // the last update sent, by name
    std::deque<std::string> queue;  // binary frames waiting for the socket
    bool flush_scheduled = false;
    bool closed = false;
    std::uint64_t sent = 0, dropped = 0, decimated = 0;
    // max_rate_hz: the token bucket of each (channel, key).
    std::unordered_map<std::uint64_t, direx::TokenBucket> buckets;
  };

  explicit Impl(BridgeServerOptions o) : options(std::move(o)) {}

  BridgeServerOptions options;
  WsServer server;
  std::thread thread;

  mutable std::mutex mutex;  // everything below
  std::map<std::uint32_t, ChannelAdvertisement> channels;
  std::uint32_t next_channel = 1;
  std::map<Hdl, std::shared_ptr<Client>, std::owner_less<Hdl>> clients;
  std::uint64_t next_client = 1;
  std::vector<Parameter> parameters;  // the values in force, as last known
  ParameterHandlers parameter_handlers;
  std::function<void(const ClientPublication&)> on_publication;
  BridgeServerStats totals;  // counters only; per_client is filled by stats()
  std::uint64_t dropped_by_closed = 0, sent_by_closed = 0, decimated_by_closed = 0;

  json ChannelJson(std::uint32_t id, const ChannelAdvertisement& c) const {
    return {{"id", id},
            {"topic", c.topic},
            {"encoding", c.encoding},
            {"schemaName", c.schema_name},
            {"schema", Base64Encode(c.schema)},
            {"schemaEncoding", c.schema_encoding}};
  }

  // Called with `mutex` held.
  json ParameterValues(const std::vector<std::string>& names, const std::string& id) const {
    json list = json::array();
    for (const Parameter& p : parameters) {
      if (!names.empty() && std::find(names.begin(), names.end(), p.name) == names.end()) continue;
      list.push_back({{"name", p.name}, {"value", p.value}, {"type", "float64"}});
    }
    json out{{"op", "parameterValues"}, {"parameters", list}};
    if (!id.empty()) out["id"] = id;
    return out;
  }
  // Called with `mutex` held.
  void Remember(const Parameter& p) {
    for (Parameter& q : parameters) {
      if (q.name == p.name) {
        q.value = p.value;
        return;
      }
    }
    parameters.push_back(p);
  }

  // Server thread only.
  void SendText(const Hdl& hdl, const json& message) {
    websocketpp::lib::error_code ec;
    server.send(hdl, message.dump(), websocketpp::frame::opcode::text, ec);
  }
  static json Status(int level, const std::string& message) {
    return {{"op", "status"}, {"level", level}, {"message", message}};
  }

  void OnOpen(Hdl hdl) {
    auto client = std::make_shared<Client>();
    client->hdl = hdl;
    websocketpp::lib::error_code ec;
    if (auto con = server.get_con_from_hdl(hdl, ec)) client->remote = con->get_remote_endpoint();
    json info{{"op", "serverInfo"},
              {"name", options.name},
              {"capabilities", json::array({"clientPublish"})},
              {"supportedEncodings", json::array({"protobuf"})},
              {"metadata", options.metadata},
              {"sessionId", std::to_string(wall_clock_id())}};
    json advertise{{"op", "advertise"}, {"channels", json::array()}};
    {
      std::lock_guard<std::mutex> lock(mutex);
      client->id = next_client++;
      if (parameter_handlers.set) {
        info["capabilities"].push_back("parameters");
        info["capabilities"].push_back("parametersSubscribe");
      }
      for (const auto& [id, c] : channels) advertise["channels"].push_back(ChannelJson(id, c));
      clients[hdl] = client;
    }
    SendText(hdl, info);
    SendText(hdl, advertise);
  }

  static std::uint64_t wall_clock_id() {
    return static_cast<std::uint64_t>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                          std::chrono::system_clock::now().time_since_epoch())
                                          .count());
  }

  void OnClose(Hdl hdl) {
    std::lock_guard<std::mutex> lock(mutex);
    const auto it = clients.find(hdl);
    if (it == clients.end()) return;
    it->second->closed = true;
    dropped_by_closed += it->second->dropped + it->second->queue.size();
    sent_by_closed += it->second->sent;
    decimated_by_closed += it->second->decimated;
    clients.erase(it);
  }

  bool Validate(Hdl hdl) {
    auto con = server.get_con_from_hdl(hdl);
    for (const std::string& p : con->get_requested_subprotocols()) {
      if (p == kSubprotocol) {
        con->select_subprotocol(p);
        return true;
      }
    }
    con->set_status(websocketpp::http::status_code::bad_request);
    con->set_body(std::string("direx-monitor bridge speaks only the subprotocol ") + kSubprotocol +
                  "\n");
    return false;
  }

  void OnHttp(Hdl hdl) {
    auto con = server.get_con_from_hdl(hdl);
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++totals.http_requests;
    }
    std::string path = con->get_resource();
    path = path.substr(0, path.find_first_of("?#"));
    if (path == "/") path = "/index.html";
    const auto not_found = [&](const std::string& why) {
      con->set_status(websocketpp::http::status_code::not_found);
      con->append_header("Content-Type", "text/plain; charset=utf-8");
      con->set_body(why + "\n");
    };
    if (options.static_dir.empty())
      return not_found("this bridge serves no page (no --static-dir)");
    if (path.find("..") != std::string::npos) return not_found("no such file");
    std::ifstream in(options.static_dir + path, std::ios::binary);
    if (!in) {
      return not_found(path == "/index.html"
                           ? "the live view page is not built: " + options.static_dir +
                                 "/index.html is missing (run monitor/web/install.sh, then build)"
                           : "no such file: " + path);
    }
    std::stringstream body;
    body << in.rdbuf();
    con->set_status(websocketpp::http::status_code::ok);
    con->append_header("Content-Type", ContentType(path));
    con->append_header("Cache-Control", "no-store");
    con->set_body(body.str());
  }

  void OnMessage(Hdl hdl, WsServer::message_ptr message) {
    std::shared_ptr<Client> client;
    {
      std::lock_guard<std::mutex> lock(mutex);
      const auto it = clients.find(hdl);
      if (it == clients.end()) return;
      client = it->second;
    }
    const std::string& data = message->get_payload();
    if (message->get_opcode() == websocketpp::frame::opcode::binary) return OnBinary(*client, data);
    json m;
    try {
      m = json::parse(data);
      const std::string op = m.at("op").get<std::string>();
      if (op == "subscribe") return Subscribe(*client, m.at("subscriptions"));
      if (op == "unsubscribe") return Unsubscribe(*client, m.at("subscriptionIds"));
      if (op == "advertise") return ClientAdvertise(*client, m.at("channels"));
      if (op == "unadvertise") return ClientUnadvertise(*client, m.at("channelIds"));
      if (op == "getParameters") return GetParameters(*client, m);
      if (op == "setParameters") return SetParameterValues(client, m);
      if (op == "subscribeParameterUpdates") return SubscribeParameterUpdates(*client, m, true);
      if (op == "unsubscribeParameterUpdates") return SubscribeParameterUpdates(*client, m, false);
      SendText(hdl, Status(1, "unsupported operation '" + op + "'"));
    } catch (const json::exception& e) {
      BadMessage(*client, std::string("malformed request: ") + e.what());
    }
  }

  void BadMessage(Client& client, const std::string& why) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      ++totals.bad_client_messages;
    }
    SendText(client.hdl, Status(2, why));
  }

  void Subscribe(Client& client, const json& list) {
    std::vector<std::string> refused;
    {
      std::lock_guard<std::mutex> lock(mutex);
      for (const json& s : list) {
        const auto id = s.at("id").get<std::uint32_t>();
        const auto channel = s.at("channelId").get<std::uint32_t>();
        if (!channels.count(channel)) {
          refused.push_back("no channel " + std::to_string(channel));
        } else if (client.subscription_channel.count(id)) {
          refused.push_back("subscription id " + std::to_string(id) + " is in use");
        } else if (client.channel_subscription.count(channel)) {
          refused.push_back("channel " + std::to_string(channel) + " is already subscribed");
        } else {
          client.subscription_channel[id] = channel;
          client.channel_subscription[channel] = id;
        }
      }
    }
    for (const std::string& r : refused) BadMessage(client, "subscribe: " + r);
  }

  void Unsubscribe(Client& client, const json& ids) {
    std::lock_guard<std::mutex> lock(mutex);
    for (const json& j : ids) {
      const auto id = j.get<std::uint32_t>();
      const auto it = client.subscription_channel.find(id);
      if (it == client.subscription_channel.end()) continue;
      client.channel_subscription.erase(it->second);
      client.subscription_channel.erase(it);
    }
  }

  void ClientAdvertise(Client& client, const json& list) {
    std::lock_guard<std::mutex> lock(mutex);
    for (const json& c : list) {
      client.advertised[c.at("id").get<std::uint32_t>()] = {c.at("topic").get<std::string>(),
                                                            c.at("encoding").get<std::string>(),
                                                            c.value("schemaName", std::string())};
    }
  }

  void ClientUnadvertise(Client& client, const json& ids) {
    std::lock_guard<std::mutex> lock(mutex);
    for (const json& j : ids) client.advertised.erase(j.get<std::uint32_t>());
  }

  void OnBinary(Client& client, const std::string& data) {
    if (data.size() < 5 || static_cast<std::uint8_t>(data[0]) != kMessageData) {
      return BadMessage(client,
                        "binary message: expected opcode 1 (client message data) with a "
                        "channel id, got " +
                            std::to_string(data.size()) + " bytes");
    }
    const std::uint32_t id = GetU32(data.data() + 1);
    ClientPublication p;
    std::function<void(const ClientPublication&)> handler;
    {
      std::lock_guard<std::mutex> lock(mutex);
      const auto it = client.advertised.find(id);
      if (it == client.advertised.end()) {
        ++totals.bad_client_messages;
      } else {
        p.topic = it->second.topic;
        p.encoding = it->second.encoding;
        p.schema_name = it->second.schema_name;
        handler = on_publication;
        ++totals.client_messages;
      }
    }
    if (p.topic.empty()) {
      SendText(client.hdl, Status(2, "client message on channel " + std::to_string(id) +
                                         ", which this client did not advertise"));
      return;
    }
    p.client = client.id;
    p.payload = std::string_view(data).substr(5);
    if (handler) handler(p);
  }

  void GetParameters(Client& client, const json& m) {
    std::vector<std::string> names = m.value("parameterNames", std::vector<std::string>());
    std::function<std::vector<Parameter>()> get;
    {
      std::lock_guard<std::mutex> lock(mutex);
      get = parameter_handlers.get;
    }
    const std::vector<Parameter> now = get ? get() : std::vector<Parameter>();
    json reply;
    {
      std::lock_guard<std::mutex> lock(mutex);
      for (const Parameter& p : now) Remember(p);
      reply = ParameterValues(names, m.value("id", std::string()));
    }
    SendText(client.hdl, reply);
  }

  void SubscribeParameterUpdates(Client& client, const json& m, bool subscribe) {
    const auto names = m.at("parameterNames").get<std::vector<std::string>>();
    std::lock_guard<std::mutex> lock(mutex);
    for (const std::string& n : names) {
      if (subscribe) {
        client.parameter_updates.insert(n);
      } else {
        client.parameter_updates.erase(n);
      }
    }
  }

  // One setParameters: answered once every change asked is done.
  struct ParameterRequest {
    std::shared_ptr<Client> client;
    std::string id;
    std::vector<std::string> names;
    std::size_t left = 0;
    std::vector<std::string> errors;
  };

  void SetParameterValues(const std::shared_ptr<Client>& client, const json& m) {
    decltype(parameter_handlers.set) set;
    {
      std::lock_guard<std::mutex> lock(mutex);
      set = parameter_handlers.set;
    }
    auto request = std::make_shared<ParameterRequest>();
    request->client = client;
    request->id = m.value("id", std::string());
    std::vector<std::pair<Parameter, std::string>> asked;  // change, or why not
    for (const json& p : m.at("parameters")) {
      Parameter parameter{p.at("name").get<std::string>(), 0};
      request->names.push_back(parameter.name);
      const json& v = p.contains("value") ? p.at("value") : json();
      std::string error;
      if (!v.is_number()) {
        error = "parameter '" + parameter.name + "': expected a number, got " + v.dump();
      } else if (!set) {
        error = "this bridge has no parameters";
      } else {
        parameter.value = v.get<double>();
      }
      asked.emplace_back(parameter, error);
    }
    request->left = asked.size() + 1;  // + 1: this loop, so that the reply waits for it
    const auto done = [this, request](const std::string& error, std::optional<double> in_force,
                                      const std::string& name) {
      std::lock_guard<std::mutex> lock(mutex);
      if (!error.empty()) request->errors.push_back(error);
      if (in_force) Remember({name, *in_force});
      if (--request->left > 0) return;
      json reply = ParameterValues(request->names, request->id);
      std::vector<json> statuses;
      for (const std::string& e : request->errors) {
        json status = Status(2, e);
        if (!request->id.empty()) status["id"] = request->id;
        statuses.push_back(status);
      }
      asio::post(server.get_io_service(), [this, request, reply, statuses] {
        if (request->client->closed) return;
        for (const json& status : statuses) SendText(request->client->hdl, status);
        SendText(request->client->hdl, reply);
      });
    };
    for (const auto& [parameter, error] : asked) {
      if (!error.empty()) {
        done(error, std::nullopt, parameter.name);
        continue;
      }
      const std::string name = parameter.name;
      set(parameter, [done, name](const std::string& e, std::optional<double> in_force) {
        done(e, in_force, name);
      });
    }
    done("", std::nullopt, "");
  }

  // Hands queued frames to the socket while it buffers less than the high
  // water mark; retries shortly when it does not drain. Server thread only.
  void Flush(const std::shared_ptr<Client>& client) {
    std::vector<std::string> batch;
    WsServer::connection_ptr con;
    {
      std::lock_guard<std::mutex> lock(mutex);
      client->flush_scheduled = false;
      if (client->closed) return;
      websocketpp::lib::error_code ec;
      con = server.get_con_from_hdl(client->hdl, ec);
      if (ec || !con) return;
      std::size_t buffered = con->get_buffered_amount();
      while (!client->queue.empty() && buffered < options.client_high_water_bytes) {
        buffered += client->queue.front().size();
        batch.push_back(std::move(client->queue.front()));
        client->queue.pop_front();
      }
      client->sent += batch.size();
      if (!client->queue.empty()) {
        client->flush_scheduled = true;
        auto timer = std::make_shared<asio::steady_timer>(server.get_io_service(),
                                                          std::chrono::milliseconds(5));
        timer->async_wait([this, client, timer](const std::error_code&) { Flush(client); });
      }
    }
    for (const std::string& frame : batch) {
      con->send(frame.data(), frame.size(), websocketpp::frame::opcode::binary);
    }
  }
};

BridgeServer::BridgeServer(BridgeServerOptions options)
    : impl_(std::make_unique<Impl>(std::move(options))) {
  Impl& i = *impl_;
  // websocketpp would log to stdout and stderr; a lost client is no error
  // of the bridge (its counters tell).
  i.server.clear_access_channels(websocketpp::log::alevel::all);
  i.server.clear_error_channels(websocketpp::log::elevel::all);
  i.server.init_asio();
  i.server.set_reuse_addr(true);
  i.server.set_open_handler([&i](Hdl h) { i.OnOpen(h); });
  i.server.set_close_handler([&i](Hdl h) { i.OnClose(h); });
  i.server.set_fail_handler([&i](Hdl h) { i.OnClose(h); });
  i.server.set_validate_handler([&i](Hdl h) { return i.Validate(h); });
  i.server.set_http_handler([&i](Hdl h) { i.OnHttp(h); });
  i.server.set_message_handler([&i](Hdl h, WsServer::message_ptr m) { i.OnMessage(h, m); });
  const std::string where = i.options.address + ":" + std::to_string(i.options.port);
  std::error_code ec;
  const auto address = asio::ip::make_address(i.options.address, ec);
  if (ec)
    throw std::runtime_error("bridge: bad address '" + i.options.address + "': " + ec.message());
  i.server.listen(asio::ip::tcp::endpoint(address, i.options.port), ec);
  if (ec) throw std::runtime_error("bridge: cannot listen on " + where + ": " + ec.message());
  i.server.start_accept(ec);
  if (ec) throw std::runtime_error("bridge: cannot accept on " + where + ": " + ec.message());
  port_ = i.server.get_local_endpoint(ec).port();
  i.thread = std::thread([&i] { i.server.run(); });
}

BridgeServer::~BridgeServer() {
  Impl& i = *impl_;
  // Close every client politely, then stop the loop.
  asio::post(i.server.get_io_service(), [&i] {
    websocketpp::lib::error_code ec;
    i.server.stop_listening(ec);
    std::vector<Hdl> open;
    {
      std::lock_guard<std::mutex> lock(i.mutex);
      for (const auto& [h, c] : i.clients) open.push_back(h);
    }
    for (const Hdl& h : open)
      i.server.close(h, websocketpp::close::status::going_away, "bridge stops", ec);
  });
  // The close handshakes take a moment; the loop ends by itself when no
  // connection is left, else it is stopped after a grace period.
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(500);
  while (std::chrono::steady_clock::now() < deadline && !i.server.stopped()) {
    {
      std::lock_guard<std::mutex> lock(i.mutex);
      if (i.clients.empty()) break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  i.server.stop();
  if (i.thread.joinable()) i.thread.join();
}

std::uint32_t BridgeServer::AddChannel(const ChannelAdvertisement& channel) {
  Impl& i = *impl_;
  std::uint32_t id;
  json advertise{{"op", "advertise"}, {"channels", json::array()}};
  std::vector<Hdl> open;
  {
    std::lock_guard<std::mutex> lock(i.mutex);
    id = i.next_channel++;
    i.channels[id] = channel;
    advertise["channels"].push_back(i.ChannelJson(id, channel));
    for (const auto& [h, c] : i.clients) open.push_back(h);
  }
  if (!open.empty()) {
    asio::post(i.server.get_io_service(), [&i, open, text = advertise] {
      for (const Hdl& h : open) i.SendText(h, text);
    });
  }
  return id;
}

std::map<std::string, std::uint32_t> BridgeServer::channels() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  std::map<std::string, std::uint32_t> out;
  for (const auto& [id, c] : impl_->channels) out[c.topic] = id;
  return out;
}

bool BridgeServer::HasSubscribers(std::uint32_t channel) const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  for (const auto& [h, c] : impl_->clients) {
    if (c->channel_subscription.count(channel)) return true;
  }
  return false;
}

std::size_t BridgeServer::subscriptions() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  std::size_t n = 0;
  for (const auto& [h, c] : impl_->clients) n += c->subscription_channel.size();
  return n;
}

void BridgeServer::Publish(std::uint32_t channel, std::uint64_t log_time_ns,
                           std::string_view payload, std::uint32_t key) {
  Impl& i = *impl_;
  const double rate = i.options.max_rate_hz;
  const auto now =
      rate > 0 ? std::chrono::steady_clock::now() : std::chrono::steady_clock::time_point{};
  std::lock_guard<std::mutex> lock(i.mutex);
  ++i.totals.published;
  for (const auto& [h, c] : i.clients) {
    const auto s = c->channel_subscription.find(channel);
    if (s == c->channel_subscription.end()) continue;
    if (rate > 0) {
      // A second's worth of burst, refilled at `rate`.
      const double burst = std::max(1.0, rate);
      if (!c->buckets[static_cast<std::uint64_t>(channel) << 32 | key].take(rate, burst, now)) {
        ++c->decimated;
        continue;
      }
    }
    std::string frame(13 + payload.size(), '\0');
    frame[0] = static_cast<char>(kMessageData);
    PutU32(&frame[1], s->second);
    PutU64(&frame[5], log_time_ns);
    std::memcpy(&frame[13], payload.data(), payload.size());
    if (c->queue.size() >= i.options.client_queue_messages) {
      // The freshest data matters most to a viewer: the oldest goes.
      c->queue.pop_front();
      ++c->dropped;
    }
    c->queue.push_back(std::move(frame));
    if (!c->flush_scheduled) {
      c->flush_scheduled = true;
      if (i.options.flush_interval_ms <= 0) {
        asio::post(i.server.get_io_service(), [&i, client = c] { i.Flush(client); });
      } else {
        // The timer is made on the server thread, which runs it.
        asio::post(i.server.get_io_service(), [&i, client = c] {
          auto timer = std::make_shared<asio::steady_timer>(
              i.server.get_io_service(), std::chrono::milliseconds(i.options.flush_interval_ms));
          timer->async_wait([&i, client, timer](const std::error_code&) { i.Flush(client); });
        });
      }
    }
  }
}

void BridgeServer::SendStatus(int level, const std::string& message, std::uint64_t client) {
  Impl& i = *impl_;
  std::vector<Hdl> to;
  {
    std::lock_guard<std::mutex> lock(i.mutex);
    for (const auto& [h, c] : i.clients) {
      if (client == 0 || c->id == client) to.push_back(h);
    }
  }
  if (to.empty()) return;
  asio::post(i.server.get_io_service(), [&i, to, text = Impl::Status(level, message)] {
    for (const Hdl& h : to) i.SendText(h, text);
  });
}

void BridgeServer::OnClientPublication(std::function<void(const ClientPublication&)> handler) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->on_publication = std::move(handler);
}

void BridgeServer::SetParameterHandlers(ParameterHandlers handlers) {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->parameter_handlers = std::move(handlers);
}

void BridgeServer::UpdateParameter(const Parameter& parameter) {
  Impl& i = *impl_;
  std::vector<Hdl> to;
  json values;
  {
    std::lock_guard<std::mutex> lock(i.mutex);
    i.Remember(parameter);
    for (const auto& [h, c] : i.clients) {
      if (!c->parameter_updates.count(parameter.name)) continue;
      const auto told = c->told.find(parameter.name);
      if (told != c->told.end() && told->second == parameter.value) continue;
      c->told[parameter.name] = parameter.value;
      to.push_back(h);
    }
    values = i.ParameterValues({parameter.name}, "");
  }
  if (to.empty()) return;
  asio::post(i.server.get_io_service(), [&i, to, values] {
    for (const Hdl& h : to) i.SendText(h, values);
  });
}

BridgeServerStats BridgeServer::stats() const {
  const Impl& i = *impl_;
  std::lock_guard<std::mutex> lock(i.mutex);
  BridgeServerStats s = i.totals;
  s.clients = i.clients.size();
  s.sent = i.sent_by_closed;
  s.dropped = i.dropped_by_closed;
  s.decimated = i.decimated_by_closed;
  for (const auto& [h, c] : i.clients) {
    ClientStats cs;
    cs.id = c->id;
    cs.remote = c->remote;
    cs.subscriptions = c->subscription_channel.size();
    cs.sent = c->sent;
    cs.dropped = c->dropped;
    cs.decimated = c->decimated;
    cs.queued = c->queue.size();
    s.sent += c->sent;
    s.dropped += c->dropped;
    s.decimated += c->decimated;
    s.per_client.push_back(cs);
  }
  return s;
}

}  // namespace direx::monitor
