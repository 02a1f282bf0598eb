// Recordings written by direx_mcap are read back by readers that share no code
// with it: @mcap/core + protobufjs on node, and a Python reader on Debian's
// python3-protobuf. Counts and decoded fields must match what was written.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "direx/idl/controller.pb.h"
#include "direx/idl/metric.pb.h"
#include "direx/idl/schema.pb.h"
#include "direx/idl/sensor.pb.h"
#include "monitor/mcap_writer.h"
#include "monitor/proto_schema.h"

namespace direx::monitor {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string kTestDir = DIREX_MONITOR_TEST_DIR;

// Runs a command and returns its standard output; fails the test on a
// non-zero exit.
std::string Run(const std::string& command) {
  std::string out;
  std::FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) {
    ADD_FAILURE() << "cannot run " << command;
    return out;
  }
  char buf[4096];
  std::size_t n;
  while ((n = std::fread(buf, 1, sizeof(buf), pipe)) > 0) out.append(buf, n);
  const int status = ::pclose(pipe);
  EXPECT_EQ(status, 0) << command << "\n" << out;
  return out;
}

json RunReader(const std::string& command) {
  const std::string out = Run(command);
  try {
    return json::parse(out);
  } catch (const json::exception& e) {
    ADD_FAILURE() << command << " printed no JSON: " << out;
    return json::object();
  }
}

std::string Node(const std::string& mode, const std::string& file) {
  return "cd '" + kTestDir + "/js' && node read_mcap.mjs " + mode + " '" + file + "'";
}
std::string Python(const std::string& file) {
  // Debian's interpreter, which has Debian's python3-protobuf (PATH may
  // start with another python3).
  return "/usr/bin/python3 '" + kTestDir + "/py/read_mcap.py' '" + file + "'";
}

// What the test wrote, per topic.
struct Expected {
  std::string schema;
  std::uint64_t count = 0;
  std::uint64_t tick_sum = 0;
};

class Recording {
 public:
  explicit Recording(const std::string& path) : writer_(path, Options()) {}

  static mcap::WriterOptions Options() {
    mcap::WriterOptions o;
    o.chunk_size = 4096;  // many chunks
    return o;
  }

  template <class Msg>
  std::uint16_t Channel(const std::string& topic) {
    const auto* d = Msg::descriptor();
    const auto schema = writer_.AddSchema(d->full_name(), "protobuf", FileDescriptorSetFor(d));
    const auto id = writer_.AddChannel(schema, topic, "protobuf");
    expected_[topic].schema = d->full_name();
    topic_of_[id] = topic;
    return id;
  }

  void Write(std::uint16_t channel, const google::protobuf::Message& m, std::uint64_t tick) {
    const std::uint64_t log_time = 1'700'000'000'000'000'000ULL + 1000 * (++sequence_);
    writer_.Write(channel, sequence_, log_time, log_time - 500, m.SerializeAsString());
    Expected& e = expected_[topic_of_[channel]];
    ++e.count;
    e.tick_sum += tick;
  }

  mcap::Writer& writer() { return writer_; }
  const std::map<std::string, Expected>& expected() const { return expected_; }

 private:
  mcap::Writer writer_;
  std::map<std::string, Expected> expected_;
  std::map<std::uint16_t, std::string> topic_of_;
  std::uint32_t sequence_ = 0;
};

// Writes a recording of direx messages: sensor samples, controller state,
// metrics with labels, and a schema announcement (which imports
// google/protobuf/descriptor.proto).
void Fill(Recording* r, int steps) {
  const auto sensors = r->Channel<SensorSample>("sensors");
  const auto state = r->Channel<ControllerState>("controller_state");
  const auto metrics = r->Channel<Metric>("metrics");
  const auto schema = r->Channel<SchemaAnnouncement>("schema");
  SchemaAnnouncement announcement;
  announcement.set_service("test");
  SensorSample::descriptor()->file()->CopyTo(announcement.mutable_files()->add_file());
  r->Write(schema, announcement, 0);
  for (int t = 0; t < steps; ++t) {
    for (std::uint32_t robot = 0; robot < 2; ++robot) {
      SensorSample s;
      s.set_robot_id(robot);
      s.set_tick(static_cast<std::uint64_t>(t));
      for (int k = 0; k < 6; ++k) s.add_values(0.01 * k * t);
      r->Write(sensors, s, s.tick());
    }
    ControllerState c;
    c.set_tick(static_cast<std::uint64_t>(t));
    c.set_tle(1.0 / (1 + t));
    r->Write(state, c, c.tick());
    if (t % 25 == 0) {
      Metric m;
      m.set_name("nrmse");
      m.set_tick(static_cast<std::uint64_t>(t));
      (*m.mutable_labels())["primitive"] = std::to_string(t / 25);
      r->Write(metrics, m, m.tick());
    }
  }
}

void ExpectMatches(const json& got, const std::map<std::string, Expected>& expected,
                   const std::string& who) {
  ASSERT_TRUE(got.contains("topics")) << who << ": " << got.dump();
  EXPECT_TRUE(got["error"].is_null()) << who << ": " << got["error"];
  std::uint64_t total = 0;
  for (const auto& [topic, e] : expected) {
    ASSERT_TRUE(got["topics"].contains(topic)) << who << " misses " << topic << ": " << got.dump();
    const json& t = got["topics"][topic];
    EXPECT_EQ(t["schema"], e.schema) << who << " " << topic;
    EXPECT_EQ(t["count"].get<std::uint64_t>(), e.count) << who << " " << topic;
    EXPECT_EQ(t["decoded"].get<std::uint64_t>(), e.count) << who << " " << topic;
    EXPECT_EQ(t["decode_errors"].get<std::uint64_t>(), 0u) << who << " " << topic;
    EXPECT_EQ(t["tick_sum"].get<std::string>(), std::to_string(e.tick_sum)) << who << " " << topic;
    EXPECT_EQ(t["publish_before_log"].get<std::uint64_t>(), e.count) << who << " " << topic;
    total += e.count;
  }
  EXPECT_EQ(got["total"].get<std::uint64_t>(), total) << who;
}

class IndependentReaders : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fs::exists(kTestDir + "/js/node_modules/@mcap/core"))
        << "npm packages missing: run tests/monitor/js/install.sh";
    dir_ = fs::temp_directory_path() / ("direx_readers_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(IndependentReaders, DecodeEveryMessageOfACleanRecording) {
  const std::string path = (dir_ / "clean.mcap").string();
  std::map<std::string, Expected> expected;
  {
    Recording r(path);
    Fill(&r, 400);
    expected = r.expected();
  }
  const json indexed = RunReader(Node("indexed", path));
  ExpectMatches(indexed, expected, "@mcap/core indexed");
  EXPECT_TRUE(indexed["complete"].get<bool>());
  EXPECT_EQ(indexed["statistics_message_count"], indexed["total"]);

  const json stream = RunReader(Node("stream", path));
  ExpectMatches(stream, expected, "@mcap/core stream");
  EXPECT_TRUE(stream["complete"].get<bool>());

  const json python = RunReader(Python(path));
  ExpectMatches(python, expected, "python3-protobuf");
  EXPECT_TRUE(python["complete"].get<bool>());
}

// A recording whose writer never closed (as after kill -9): the streaming
// readers get every flushed message and stop cleanly at the end.
TEST_F(IndependentReaders, DecodeAnUnclosedRecordingUpToTheLastFlush) {
  const std::string path = (dir_ / "open.mcap").string();
  Recording r(path);
  Fill(&r, 300);
  r.writer().Flush();
  const auto flushed = r.expected();
  SensorSample late;
  late.set_tick(99999);
  r.Write(1, late, late.tick());  // not flushed: must not appear

  const json stream = RunReader(Node("stream", path));
  ExpectMatches(stream, flushed, "@mcap/core stream");
  EXPECT_FALSE(stream["complete"].get<bool>());

  const json python = RunReader(Python(path));
  ExpectMatches(python, flushed, "python3-protobuf");
  EXPECT_FALSE(python["complete"].get<bool>());
}

}  // namespace
}  // namespace direx::monitor
