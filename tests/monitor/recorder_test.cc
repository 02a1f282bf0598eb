// The recorder and replay on the in-memory bus (no DDS): every published
// message lands in the MCAP file with its schema and times; a foreign type is
// recorded once the schema topic announces it; a replay republishes it all.
#include "monitor/recorder.h"

#include <fcntl.h>
#include <gmock/gmock.h>
#include <google/protobuf/descriptor.pb.h>
#include <gtest/gtest.h>
#include <malloc.h>
#include <sched.h>
#include <sys/ioctl.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <thread>

#include "direx/idl/controller.pb.h"
#include "direx/idl/schema.pb.h"
#include "direx/idl/sensor.pb.h"
#include "monitor/mcap_reader.h"
#include "monitor/replay.h"
#include "services/runtime/memory_bus.h"
#include "services/runtime/topic.h"
#include "tests/support/wait.h"

namespace direx::monitor {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;

class RecorderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("direx_recorder_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  RecorderOptions Options() const {
    RecorderOptions o;
    o.recording_path = (dir_ / "recording.mcap").string();
    o.metrics_path = (dir_ / "metrics.csv").string();
    o.summary_path = (dir_ / "summary.json").string();
    o.flush_period_s = 0.05;
    return o;
  }

  // Topic -> (count, schema name) read back from a recording.
  static std::map<std::string, std::pair<int, std::string>> Count(const std::string& path,
                                                                  mcap::ScanResult* result) {
    std::map<std::string, std::pair<int, std::string>> out;
    mcap::Reader reader(path);
    *result =
        reader.Scan([&](const mcap::Channel& c, const mcap::Schema* s, const mcap::MessageView&) {
          ++out[c.topic].first;
          out[c.topic].second = s ? s->name : "";
        });
    return out;
  }

  fs::path dir_;
};

TEST_F(RecorderTest, RecordsEveryMessageWithSchemaAndTimes) {
  auto bus = make_memory_bus();
  const auto sensors_topic = topic_of<SensorSample>("sensors", Qos::kStream);
  const auto state_topic = topic_of<ControllerState>("controller_state", Qos::kStream);
  Publisher<SensorSample> sensors(*bus, sensors_topic);
  Publisher<ControllerState> state(*bus, state_topic);
  Recorder recorder(*bus, Options());
  ASSERT_TRUE(recorder.WaitForTopics(2, milliseconds(5000)));

  for (std::uint64_t tick = 0; tick < 500; ++tick) {
    SensorSample s;
    s.set_robot_id(1);
    s.set_tick(tick);
    sensors.publish(s);
    ControllerState c;
    c.set_robot_id(1);
    c.set_tick(tick);
    c.set_tle(2.0);
    state.publish(c);
  }
  // Bytes that are no SensorSample: counted as a bad payload by the metrics,
  // and kept out of the MCAP (issue 15), in the side file. (The in-memory bus
  // has no envelope to reject; the DDS test covers that case.)
  sensors.writer().write_serialized("garbage", 0, false);
  recorder.Stop();
  EXPECT_EQ(recorder.stats().received, 1001u);
  EXPECT_EQ(recorder.stats().written, 1000u);
  EXPECT_EQ(recorder.stats().rejected, 1u);
  EXPECT_EQ(recorder.stats().invalid, 0u);

  mcap::ScanResult result;
  const auto counts = Count((dir_ / "recording.mcap").string(), &result);
  EXPECT_TRUE(result.complete) << result.stop_reason;
  EXPECT_EQ(counts.at("sensors"), std::make_pair(500, std::string("direx.SensorSample")));
  EXPECT_EQ(counts.at("controller_state"),
            std::make_pair(500, std::string("direx.ControllerState")));

  // The summary holds the metrics and the recorder's counters.
  std::ifstream in(dir_ / "summary.json");
  const auto summary = nlohmann::json::parse(in);
  EXPECT_EQ(summary["topics"]["sensors"]["count"], 501);
  EXPECT_EQ(summary["topics"]["sensors"]["bad_payload"], 1);
  EXPECT_EQ(summary["topics"]["sensors"]["dropped"], 0);
  EXPECT_DOUBLE_EQ(summary["robots"]["1"]["tle_mean"].get<double>(), 2.0);
  EXPECT_EQ(summary["recorder"]["written"], 1000);
  EXPECT_EQ(summary["recorder"]["rejected"], 1);
  EXPECT_TRUE(fs::file_size(dir_ / "metrics.csv") > 0);
}

// Issue 15: 200 payloads that are not the topic's type used to make the MCAP
// undecodable. They stay out of it, counted, each with its writer's GUID.
TEST_F(RecorderTest, KeepsPayloadsThatDoNotDecodeOutOfTheRecording) {
  auto bus = make_memory_bus();
  Publisher<SensorSample> sensors(*bus, topic_of<SensorSample>("sensors", Qos::kStream));
  RecorderOptions o = Options();
  o.rejected_path = (dir_ / "rejected_samples.jsonl").string();
  Recorder recorder(*bus, o);
  ASSERT_TRUE(recorder.WaitForTopics(1, milliseconds(5000)));
  for (int i = 0; i < 200; ++i) {
    SensorSample s;
    s.set_robot_id(0);
    s.set_tick(static_cast<std::uint64_t>(i));
    sensors.publish(s);
    // A length-delimited field 1 of 16 bytes with only 3 behind it: truncated.
    sensors.writer().write_serialized(
        std::string("\x0a\x10"
                    "abc",
                    5));
  }
  recorder.Stop();
  EXPECT_EQ(recorder.stats().written, 200u);
  EXPECT_EQ(recorder.stats().rejected, 200u);

  // Every message in the file decodes as its schema says.
  int decoded = 0, failed = 0;
  mcap::Reader reader((dir_ / "recording.mcap").string());
  const auto result =
      reader.Scan([&](const mcap::Channel&, const mcap::Schema*, const mcap::MessageView& m) {
        SensorSample s;
        (s.ParseFromArray(m.data.data(), static_cast<int>(m.data.size())) ? decoded : failed)++;
      });
  EXPECT_TRUE(result.complete) << result.stop_reason;
  EXPECT_EQ(decoded, 200);
  EXPECT_EQ(failed, 0);

  std::ifstream side(dir_ / "rejected_samples.jsonl");
  std::string line;
  int lines = 0;
  while (std::getline(side, line)) {
    const auto j = nlohmann::json::parse(line);
    EXPECT_EQ(j["topic"], "sensors");
    EXPECT_EQ(j["reason"], "does not decode");
    EXPECT_EQ(j["writer_guid"].get<std::string>().size(), 32u);
    EXPECT_EQ(j["payload_hex"], "0a10616263");
    ++lines;
  }
  EXPECT_EQ(lines, 200);
  std::ifstream in(dir_ / "summary.json");
  EXPECT_EQ(nlohmann::json::parse(in)["recorder"]["rejected_by_topic"]["sensors"], 200);
}

// Issue 15: a full disk aborted the recorder and left summary.json empty. On a
// 1 MiB tmpfs in a private mount namespace, the recording ends at its last
// complete record, readable, and the summary is written.
TEST_F(RecorderTest, AFullDiskEndsTheRecordingCleanlyWithItsSummary) {
  if (::unshare(CLONE_NEWNS) != 0)
    GTEST_SKIP() << "needs a mount namespace: " << std::strerror(errno);
  ASSERT_EQ(::mount(nullptr, "/", nullptr, MS_REC | MS_PRIVATE, nullptr), 0)
      << std::strerror(errno);
  const fs::path disk = dir_ / "disk";
  fs::create_directories(disk);
  ASSERT_EQ(::mount("tmpfs", disk.c_str(), "tmpfs", 0, "size=1m"), 0) << std::strerror(errno);
  RecorderOptions o;
  o.recording_path = (disk / "recording.mcap").string();
  o.summary_path = (disk / "summary.json").string();
  o.flush_period_s = 0.02;
  o.chunk_size = 32 << 10;
  std::string failure;
  std::uint64_t published = 0;
  {
    auto bus = make_memory_bus();
    Publisher<SensorSample> sensors(*bus, topic_of<SensorSample>("sensors", Qos::kStream));
    Recorder recorder(*bus, o);
    ASSERT_TRUE(recorder.WaitForTopics(1, milliseconds(5000)));
    SensorSample s;
    s.set_robot_id(0);
    for (int i = 0; i < 40; ++i) s.add_values(0.5 + i);
    // Until the disk is full: 1 MiB holds about 3,000 of these.
    ASSERT_TRUE(direx::testing::wait_until(
        [&] {
          for (int i = 0; i < 200; ++i) {
            s.set_tick(published++);
            sensors.publish(s);
          }
          return !recorder.failure().empty();
        },
        std::chrono::seconds(30)));
    recorder.Stop();
    failure = recorder.failure();
    EXPECT_GT(recorder.stats().unwritten, 0u);
  }
  EXPECT_THAT(failure, ::testing::HasSubstr("No space left on device"));
  mcap::Reader reader(o.recording_path);
  std::uint64_t read = 0;
  const auto result =
      reader.Scan([&](const mcap::Channel&, const mcap::Schema*, const mcap::MessageView& m) {
        SensorSample back;
        ASSERT_TRUE(back.ParseFromArray(m.data.data(), static_cast<int>(m.data.size())));
        EXPECT_EQ(back.tick(), read) << "in order, none missing before the cut";
        ++read;
      });
  EXPECT_TRUE(result.complete) << result.stop_reason;
  EXPECT_GT(read, 1000u);
  EXPECT_LT(read, published);
  std::ifstream in(o.summary_path);
  const auto summary = nlohmann::json::parse(in);
  EXPECT_EQ(summary["recorder"]["state"], "truncated");
  EXPECT_THAT(summary["recorder"]["error"].get<std::string>(),
              ::testing::HasSubstr("No space left"));
  EXPECT_EQ(summary["topics"]["sensors"]["count"].get<std::uint64_t>(), published);
  ::umount2(disk.c_str(), MNT_DETACH);
}

// Issue 15 (the soak): samples wait in a queue while the loop writes, and the
// queue kept the capacity of its largest backlog for the rest of the run; on
// a busy machine each longer stall added its peak (45 MiB after one 9 s stall
// at 34,000 samples/s). The recording goes to a pipe that the test fills, so
// the loop blocks in a write while 200,000 samples queue; once the pipe flows
// and they are all written, that memory is given back.
TEST_F(RecorderTest, ABacklogGivesItsMemoryBack) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "a sanitizer's allocator owns malloc in this build: mallinfo2 says nothing";
#endif
  const fs::path pipe = dir_ / "recording.mcap";
  ASSERT_EQ(::mkfifo(pipe.c_str(), 0600), 0) << std::strerror(errno);
  const int read_end = ::open(pipe.c_str(), O_RDONLY | O_NONBLOCK);
  ASSERT_GE(read_end, 0) << std::strerror(errno);
  auto heap = [] {
    const struct mallinfo2 m = mallinfo2();
    return static_cast<double>(m.uordblks + m.hblkhd);
  };
  std::uint64_t published = 0, piped = 0;
  std::thread reader;
  {
    auto bus = make_memory_bus();
    Publisher<SensorSample> sensors(*bus, topic_of<SensorSample>("sensors", Qos::kStream));
    RecorderOptions o = Options();
    o.flush_period_s = 0.02;
    o.chunk_size = 4 << 10;
    Recorder recorder(*bus, o);
    ASSERT_TRUE(recorder.WaitForTopics(1, milliseconds(5000)));
    SensorSample s;
    s.set_robot_id(0);
    for (int i = 0; i < 4; ++i) s.add_values(0.25 * i);
    // Fill the pipe to its last byte: the loop's next write blocks.
    const int filler = ::open(pipe.c_str(), O_WRONLY | O_NONBLOCK);
    ASSERT_GE(filler, 0) << std::strerror(errno);
    while (::write(filler, "x", 1) == 1) {
    }
    ASSERT_EQ(errno, EAGAIN);
    ::close(filler);
    const double before = heap();
    for (int i = 0; i < 200000; ++i) {
      s.set_tick(published++);
      sensors.publish(s);
    }
    const double queued = heap() - before;
    // The pipe flows again.
    ::fcntl(read_end, F_SETFL, 0);
    reader = std::thread([&] {
      char buffer[1 << 16];
      ssize_t n;
      while ((n = ::read(read_end, buffer, sizeof(buffer))) > 0)
        piped += static_cast<std::uint64_t>(n);
    });
    ASSERT_TRUE(direx::testing::wait_until([&] { return recorder.stats().written == published; },
                                           std::chrono::seconds(60)));
    const double after = heap();
    EXPECT_GT(queued, 16e6) << "the backlog took memory";
    EXPECT_LT(after - before, 4e6)
        << "kept " << after - before << " of the backlog's " << queued << " bytes";
    recorder.Stop();  // closes the pipe: the reader sees its end
  }
  reader.join();
  ::close(read_end);
  EXPECT_GT(piped, 200000u * 20);
}

TEST_F(RecorderTest, RecordsAForeignTypeOnceItsSchemaIsAnnounced) {
  auto bus = make_memory_bus();
  // A type that this binary has no generated code for.
  google::protobuf::FileDescriptorProto file;
  file.set_name("foreign.proto");
  file.set_package("foreign");
  file.set_syntax("proto3");
  auto* msg = file.add_message_type();
  msg->set_name("Thing");
  auto* field = msg->add_field();
  field->set_name("n");
  field->set_number(1);
  field->set_type(google::protobuf::FieldDescriptorProto::TYPE_UINT32);
  field->set_label(google::protobuf::FieldDescriptorProto::LABEL_OPTIONAL);

  TopicSpec foreign_topic;
  foreign_topic.name = "things";
  foreign_topic.type = "foreign.Thing";
  auto things = bus->create_writer(foreign_topic);

  Recorder recorder(*bus, Options());
  things->write_serialized(std::string("\x08\x05", 2));  // before the schema: not recorded
  auto subscribed = [&](const std::string& topic) {
    const auto topics = recorder.subscribed_topics();
    return std::find(topics.begin(), topics.end(), topic) != topics.end();
  };
  // The core topics are subscribed at once; a foreign one waits for its schema.
  EXPECT_TRUE(subscribed("sensors"));
  EXPECT_FALSE(subscribed("things"));

  Publisher<SchemaAnnouncement> schema(*bus, topic_of<SchemaAnnouncement>("schema", Qos::kLatched));
  SchemaAnnouncement a;
  a.set_service("foreign-service");
  auto* t = a.add_topics();
  t->set_topic("things");
  t->set_type("foreign.Thing");
  *a.mutable_files()->add_file() = file;
  schema.publish(a);
  ASSERT_TRUE(direx::testing::wait_until([&] { return subscribed("things"); }, milliseconds(5000)));
  for (int i = 0; i < 10; ++i) things->write_serialized(std::string("\x08\x07", 2));
  recorder.Stop();

  mcap::ScanResult result;
  const auto counts = Count((dir_ / "recording.mcap").string(), &result);
  EXPECT_EQ(counts.at("things"), std::make_pair(10, std::string("foreign.Thing")));
  EXPECT_EQ(counts.at("schema").first, 1);
}

TEST_F(RecorderTest, ReplayRepublishesARecording) {
  const auto sensors_topic = topic_of<SensorSample>("sensors", Qos::kStream);
  {
    auto bus = make_memory_bus();
    Publisher<SensorSample> sensors(*bus, sensors_topic);
    Recorder recorder(*bus, Options());
    ASSERT_TRUE(recorder.WaitForTopics(1, milliseconds(5000)));
    for (std::uint64_t tick = 0; tick < 200; ++tick) {
      SensorSample s;
      s.set_robot_id(static_cast<std::uint32_t>(tick % 2));
      s.set_tick(tick);
      sensors.publish(s);
    }
    recorder.Stop();
  }

  auto bus = make_memory_bus();
  std::uint64_t received = 0, tick_sum = 0, robot_sum = 0;
  Subscriber<SensorSample> sub(*bus, sensors_topic, [&](const SensorSample& s, const SampleInfo&) {
    ++received;
    tick_sum += s.tick();
    robot_sum += s.robot_id();
  });
  ReplayOptions o;
  o.as_fast_as_possible = true;
  const ReplayStats stats = Replay(*bus, (dir_ / "recording.mcap").string(), o);
  EXPECT_EQ(stats.published, 200u);
  EXPECT_EQ(stats.failed, 0u);
  EXPECT_FALSE(stats.truncated);
  EXPECT_EQ(received, 200u);
  EXPECT_EQ(tick_sum, 199u * 200u / 2u);
  EXPECT_EQ(robot_sum, 100u);
}

TEST_F(RecorderTest, ReplayKeepsTheRecordedTiming) {
  const std::string path = (dir_ / "timed.mcap").string();
  {
    mcap::Writer w(path);
    const auto c =
        w.AddChannel(w.AddSchema("direx.SensorSample", "protobuf", "x"), "sensors", "protobuf");
    for (std::uint64_t i = 0; i < 5; ++i)
      w.Write(c, 0, 1'000'000'000ULL + i * 100'000'000ULL, 0, "");
  }
  auto bus = make_memory_bus();
  ReplayOptions o;
  o.rate = 2.0;  // 0.4 s recorded -> 0.2 s replayed
  const ReplayStats stats = Replay(*bus, path, o);
  EXPECT_EQ(stats.published, 5u);
  EXPECT_NEAR(stats.recorded_s, 0.4, 1e-9);
  EXPECT_GE(stats.wall_s, 0.2);
  EXPECT_LT(stats.wall_s, 2.0);
  o.rate = 0;
  EXPECT_THROW(Replay(*bus, path, o), std::invalid_argument);
}

TEST(RobotIdOf, ReadsFieldOne) {
  SensorSample s;
  s.set_robot_id(300);
  s.set_tick(5);
  EXPECT_EQ(RobotIdOf(s.SerializeAsString()), 300u);
  EXPECT_EQ(RobotIdOf(""), 0u);
  EXPECT_EQ(RobotIdOf(std::string("\x08\xff", 2)), 0u);  // truncated varint
}

}  // namespace
}  // namespace direx::monitor
