// BridgeServer in-process, with a hand-made WebSocket client on a raw
// socket: the subprotocol handshake, and the back-pressure rule (a client
// that never reads costs the publisher nothing but dropped messages).
#include "monitor/bridge_server.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "tests/support/wait.h"

namespace direx::monitor {
namespace {

using namespace std::chrono_literals;
using direx::testing::wait_until;

TEST(Base64, EncodesAsRfc4648) {
  EXPECT_EQ(Base64Encode(""), "");
  EXPECT_EQ(Base64Encode("f"), "Zg==");
  EXPECT_EQ(Base64Encode("fo"), "Zm8=");
  EXPECT_EQ(Base64Encode("foo"), "Zm9v");
  EXPECT_EQ(Base64Encode("foobar"), "Zm9vYmFy");
  EXPECT_EQ(Base64Encode(std::string("\xff\x00\x10", 3)), "/wAQ");
}

// A WebSocket client that reads only the handshake answer, then nothing.
class RawClient {
 public:
  RawClient(int port, const std::string& subprotocol, int receive_buffer = 4096) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    // A small receive window: the server's socket fills up at once.
    setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof(receive_buffer));
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0;
    const std::string request =
        "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
        "Sec-WebSocket-Protocol: " +
        subprotocol + "\r\n\r\n";
    Send(request);
    // The status line and headers, byte by byte up to the blank line.
    char c;
    while (response_.find("\r\n\r\n") == std::string::npos && read(fd_, &c, 1) == 1) response_ += c;
  }
  ~RawClient() { close(fd_); }
  bool connected() const { return connected_; }
  const std::string& response() const { return response_; }

  // The payload of the next frame from the server (unmasked); empty at EOF.
  std::string ReadFrame() {
    unsigned char h[2];
    if (!ReadExactly(h, 2)) return "";
    std::uint64_t n = h[1] & 0x7F;
    if (n >= 126) {
      unsigned char ext[8];
      const int k = n == 126 ? 2 : 8;
      if (!ReadExactly(ext, static_cast<std::size_t>(k))) return "";
      n = 0;
      for (int i = 0; i < k; ++i) n = n << 8 | ext[i];
    }
    std::string payload(n, '\0');
    if (n > 0 && !ReadExactly(payload.data(), n)) return "";
    return payload;
  }
  // The next text frame whose JSON has this "op".
  nlohmann::json ReadOp(const std::string& op) {
    for (int i = 0; i < 100; ++i) {
      const std::string f = ReadFrame();
      if (f.empty()) break;
      const auto j = nlohmann::json::parse(f, nullptr, false);
      if (!j.is_discarded() && j.value("op", "") == op) return j;
    }
    return {};
  }

  // A masked text frame, as a client must send.
  void SendText(const std::string& text) {
    std::string frame;
    frame += static_cast<char>(0x81);
    if (text.size() < 126) {
      frame += static_cast<char>(0x80 | text.size());
    } else {
      frame += static_cast<char>(0x80 | 126);
      frame += static_cast<char>((text.size() >> 8) & 0xFF);
      frame += static_cast<char>(text.size() & 0xFF);
    }
    const char mask[4] = {0x12, 0x34, 0x56, 0x78};
    frame.append(mask, 4);
    for (std::size_t i = 0; i < text.size(); ++i) frame += static_cast<char>(text[i] ^ mask[i % 4]);
    Send(frame);
  }

 private:
  void Send(const std::string& bytes) {
    std::size_t done = 0;
    while (done < bytes.size()) {
      const ssize_t n = write(fd_, bytes.data() + done, bytes.size() - done);
      if (n <= 0) return;
      done += static_cast<std::size_t>(n);
    }
  }
  bool ReadExactly(void* out, std::size_t n) {
    auto* p = static_cast<char*>(out);
    while (n > 0) {
      const ssize_t r = read(fd_, p, n);
      if (r <= 0) return false;
      p += r;
      n -= static_cast<std::size_t>(r);
    }
    return true;
  }
  int fd_ = -1;
  bool connected_ = false;
  std::string response_;
};

BridgeServerOptions LocalAnyPort() {
  BridgeServerOptions o;
  o.port = 0;
  o.client_queue_messages = 64;
  o.client_high_water_bytes = 256 << 10;
  return o;
}

TEST(BridgeServer, RefusesAClientWithoutTheFoxgloveSubprotocol) {
  BridgeServer server(LocalAnyPort());
  RawClient client(server.port(), "something.else");
  ASSERT_TRUE(client.connected());
  EXPECT_NE(client.response().find("400"), std::string::npos) << client.response();
  EXPECT_EQ(server.stats().clients, 0u);
}

TEST(BridgeServer, ASlowClientLosesMessagesButNeverSlowsThePublisher) {
  BridgeServer server(LocalAnyPort());
  ChannelAdvertisement ad;
  ad.topic = "sensors";
  ad.schema_name = "direx.SensorSample";
  const std::uint32_t channel = server.AddChannel(ad);
  RawClient client(server.port(), "foxglove.websocket.v1");
  ASSERT_NE(client.response().find("101"), std::string::npos) << client.response();
  EXPECT_NE(client.response().find("foxglove.websocket.v1"), std::string::npos);
  client.SendText(
      nlohmann::json{{"op", "subscribe"}, {"subscriptions", {{{"id", 7}, {"channelId", channel}}}}}
          .dump());
  ASSERT_TRUE(wait_until([&] { return server.HasSubscribers(channel); }, 10s));

  // 64 MiB at a client that reads nothing: Publish returns at once every time.
  const std::string payload(16 << 10, 'x');
  constexpr int kMessages = 4096;
  const auto t0 = std::chrono::steady_clock::now();
  double slowest_s = 0;
  for (int i = 0; i < kMessages; ++i) {
    const auto a = std::chrono::steady_clock::now();
    server.Publish(channel, static_cast<std::uint64_t>(i), payload);
    slowest_s = std::max(
        slowest_s, std::chrono::duration<double>(std::chrono::steady_clock::now() - a).count());
  }
  const double total_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // Copying 64 MiB once takes well under this, even on a busy machine.
  EXPECT_LT(total_s, 5.0);
  EXPECT_LT(slowest_s, 0.5);
  const auto stats = server.stats();
  ASSERT_EQ(stats.per_client.size(), 1u);
  const ClientStats& c = stats.per_client[0];
  EXPECT_EQ(stats.published, static_cast<std::uint64_t>(kMessages));
  EXPECT_LE(c.queued, 64u);
  EXPECT_GT(c.dropped, 0u);
  // Every message is accounted for: handed to the socket, waiting, or dropped.
  EXPECT_EQ(c.sent + c.queued + c.dropped, static_cast<std::uint64_t>(kMessages));
  // The socket holds only about the high-water mark plus what is in flight.
  EXPECT_LT(c.sent * payload.size(), std::size_t{32} << 20);
}

// Issue 16: decimation keeps a viewer cheap. Each (channel, key) stream gets
// a second's worth of burst, then its rate; the rest is counted, not queued.
TEST(BridgeServer, DecimatesEachChannelAndRobotToItsRate) {
  BridgeServerOptions o = LocalAnyPort();
  o.max_rate_hz = 10;
  o.client_queue_messages = 100000;
  BridgeServer server(o);
  ChannelAdvertisement ad;
  ad.topic = "sensors";
  ad.schema_name = "direx.SensorSample";
  const std::uint32_t sensors = server.AddChannel(ad);
  ad.topic = "health";
  const std::uint32_t health = server.AddChannel(ad);
  RawClient client(server.port(), "foxglove.websocket.v1");
  ASSERT_NE(client.response().find("101"), std::string::npos) << client.response();
  client.SendText(nlohmann::json{
      {"op", "subscribe"},
      {"subscriptions", {{{"id", 1}, {"channelId", sensors}}, {{"id", 2}, {"channelId", health}}}}}
                      .dump());
  ASSERT_TRUE(wait_until([&] { return server.subscriptions() == 2; }, 10s));
  constexpr int kPerStream = 1000;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < kPerStream; ++i) {
    for (std::uint32_t robot : {0u, 1u}) server.Publish(sensors, 1, "x", robot);
  }
  for (int i = 0; i < 5; ++i) server.Publish(health, 1, "h");  // a burst of a slow topic
  const double elapsed_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const auto stats = server.stats();
  ASSERT_EQ(stats.per_client.size(), 1u);
  const ClientStats& c = stats.per_client[0];
  const std::uint64_t passed = c.sent + c.queued + c.dropped;
  EXPECT_EQ(passed + c.decimated, 2u * kPerStream + 5u);
  EXPECT_EQ(stats.decimated, c.decimated);
  // Both robots' bursts (10 each) and the whole health burst pass; then at
  // most the rate for the time it took.
  EXPECT_GE(passed, 2u * 10u + 5u);
  EXPECT_LE(static_cast<double>(passed), 2 * (10 + 10 * elapsed_s + 1) + 5) << elapsed_s;
}

// The `parameters` capability answered by its owner, later and from another
// thread (as the bridge does with the controller's replies): a refusal is an
// error status with the request's id, then the values in force; accepted
// changes are sent to the clients that subscribed to their updates, once.
TEST(BridgeServer, AnswersSetParametersWhenItsOwnerDoesAndSendsUpdatesToSubscribers) {
  BridgeServer server(LocalAnyPort());
  std::mutex mutex;
  double rate = 0.1;
  std::vector<std::thread> answers;
  ParameterHandlers h;
  h.get = [&] {
    std::lock_guard<std::mutex> lock(mutex);
    return std::vector<Parameter>{{"learning_rate", rate}, {"noise", 0.05}};
  };
  h.set = [&](const Parameter& p, ParameterHandlers::Done done) {
    answers.emplace_back([&, p, done] {
      std::lock_guard<std::mutex> lock(mutex);
      if (p.name != "learning_rate") return done("no parameter '" + p.name + "'", std::nullopt);
      if (p.value < 0 || p.value > 1)
        return done("learning_rate must be in [0, 1], got " + std::to_string(p.value), rate);
      rate = p.value;
      done("", rate);
    });
  };
  server.SetParameterHandlers(h);
  RawClient client(server.port(), "foxglove.websocket.v1", 1 << 16);
  const auto info = client.ReadOp("serverInfo");
  ASSERT_FALSE(info.is_null());
  const auto& caps = info["capabilities"];
  EXPECT_NE(std::find(caps.begin(), caps.end(), "parameters"), caps.end()) << info.dump();
  EXPECT_NE(std::find(caps.begin(), caps.end(), "parametersSubscribe"), caps.end()) << info.dump();

  client.SendText(R"({"op":"getParameters","id":"g","parameterNames":[]})");
  auto values = client.ReadOp("parameterValues");
  EXPECT_EQ(values["id"], "g");
  ASSERT_EQ(values["parameters"].size(), 2u) << values.dump();
  EXPECT_EQ(values["parameters"][0]["name"], "learning_rate");
  EXPECT_EQ(values["parameters"][0]["value"], 0.1);

  client.SendText(R"({"op":"subscribeParameterUpdates","parameterNames":["learning_rate"]})");
  client.SendText(
      R"({"op":"setParameters","id":"a","parameters":[{"name":"learning_rate","value":5}]})");
  const auto status = client.ReadOp("status");
  EXPECT_EQ(status["level"], 2) << status.dump();
  EXPECT_EQ(status["id"], "a") << status.dump();
  EXPECT_NE(status["message"].get<std::string>().find("must be in [0, 1]"), std::string::npos);
  values = client.ReadOp("parameterValues");
  EXPECT_EQ(values["id"], "a");
  ASSERT_EQ(values["parameters"].size(), 1u) << values.dump();
  EXPECT_EQ(values["parameters"][0]["value"], 0.1) << values.dump();

  client.SendText(
      R"({"op":"setParameters","id":"b","parameters":[{"name":"learning_rate","value":0.25},)"
      R"({"name":"momentum","value":1},{"name":"noise","value":"high"}]})");
  // Two refusals (the owner's and the bridge's: not a number), then the values.
  std::vector<std::string> refusals;
  for (int i = 0; i < 2; ++i) refusals.push_back(client.ReadOp("status")["message"]);
  std::sort(refusals.begin(), refusals.end());
  EXPECT_EQ(refusals[0], "no parameter 'momentum'");
  EXPECT_EQ(refusals[1], "parameter 'noise': expected a number, got \"high\"");
  values = client.ReadOp("parameterValues");
  EXPECT_EQ(values["id"], "b");
  EXPECT_EQ(values["parameters"][0]["name"], "learning_rate");
  EXPECT_EQ(values["parameters"][0]["value"], 0.25) << values.dump();

  // The owner says the value changed: one update without an id; the same
  // value again is no news.
  server.UpdateParameter({"learning_rate", 0.5});
  server.UpdateParameter({"learning_rate", 0.5});
  server.UpdateParameter({"noise", 0.2});  // not subscribed
  server.UpdateParameter({"learning_rate", 0.75});
  values = client.ReadOp("parameterValues");
  EXPECT_FALSE(values.contains("id")) << values.dump();
  EXPECT_EQ(values["parameters"][0]["value"], 0.5) << values.dump();
  values = client.ReadOp("parameterValues");
  EXPECT_EQ(values["parameters"][0]["name"], "learning_rate") << values.dump();
  EXPECT_EQ(values["parameters"][0]["value"], 0.75) << values.dump();
  for (std::thread& t : answers) t.join();
}

}  // namespace
}  // namespace direx::monitor
