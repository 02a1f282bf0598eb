// The Bus contract, run against both implementations where it applies.
#include "services/runtime/bus.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <map>
#include <mutex>
#include <random>
#include <stdexcept>
#include <thread>
#include <vector>

#include "direx/idl/common.pb.h"
#include "direx/idl/demo.pb.h"
#include "direx/idl/sensor.pb.h"
#include "services/runtime/dds_bus.h"
#include "services/runtime/memory_bus.h"
#include "services/runtime/rate_gate.h"
#include "services/runtime/topic.h"
#include "tests/support/domain.h"
#include "tests/support/wait.h"

namespace direx {
namespace {

using namespace std::chrono_literals;
using direx::testing::wait_until;

// Each test process takes its domain from tests/support/domain.h.
uint32_t kDomain() { return static_cast<uint32_t>(direx::testing::unique_domain_id()); }

std::unique_ptr<Bus> dds_bus(uint32_t domain, const std::string& name) {
  DdsOptions options;
  options.domain_id = domain;
  options.participant_name = name;
  return make_dds_bus(options);
}

struct Collected {
  std::mutex mutex;
  std::vector<Ping> messages;
  size_t size() {
    std::lock_guard<std::mutex> lock(mutex);
    return messages.size();
  }
};

TEST(TopicOf, KeyedWhenFieldOneIsRobotId) {
  EXPECT_TRUE(topic_of<SensorSample>("sensors", Qos::kStream).keyed);
  EXPECT_FALSE(topic_of<Matrix>("m", Qos::kBulk).keyed);
  EXPECT_EQ(topic_of<SensorSample>("sensors", Qos::kStream).type, "direx.SensorSample");
}

TEST(QosNames, RoundTrip) {
  for (Qos q : {Qos::kStream, Qos::kCommand, Qos::kLatched, Qos::kBulk}) {
    EXPECT_EQ(qos_from_string(to_string(q)), q);
  }
  EXPECT_THROW(qos_from_string("fast"), std::invalid_argument);
}

void exchange_in_order(Bus& writer_bus, Bus& reader_bus) {
  const auto topic = topic_of<Ping>("ping", Qos::kStream);
  Collected got;
  Subscriber<Ping> sub(reader_bus, topic, [&](const Ping& p, const SampleInfo& info) {
    EXPECT_GT(info.writer_sequence, 0u);
    std::lock_guard<std::mutex> lock(got.mutex);
    got.messages.push_back(p);
  });
  Publisher<Ping> pub(writer_bus, topic);
  // Both sides must have matched: a reader drops data from a writer it does
  // not know yet, and the writer keeps only its history depth for repair.
  ASSERT_TRUE(pub.writer().wait_for_readers(1, 5s));
  ASSERT_TRUE(sub.reader().wait_for_writers(1, 5s));
  for (uint64_t i = 0; i < 200; ++i) {
    Ping p;
    p.set_robot_id(static_cast<uint32_t>(i % 3));
    p.set_seq(i);
    p.set_payload(std::string(i % 17, 'x'));
    ASSERT_TRUE(pub.publish(p));
  }
  ASSERT_TRUE(wait_until([&] { return got.size() == 200; }, 5s)) << got.size();
  for (uint64_t i = 0; i < 200; ++i) {
    EXPECT_EQ(got.messages[i].seq(), i);
    EXPECT_EQ(got.messages[i].payload().size(), i % 17);
  }
}

TEST(MemoryBus, DeliversEveryMessageInOrder) {
  auto bus = make_memory_bus();
  exchange_in_order(*bus, *bus);
}

TEST(DdsBus, DeliversEveryMessageInOrderBetweenParticipants) {
  auto a = dds_bus(kDomain(), "a");
  auto b = dds_bus(kDomain(), "b");
  exchange_in_order(*a, *b);
}

TEST(RateGate, PassesASecondsWorthThenTheRatePerWriterAndRobot) {
  using Clock = RateGate::Clock;
  const Clock::time_point t0{};
  const Guid a{1}, b{2};
  RateGate gate(100);
  // 1 kHz for 3 s: a burst of 100, then 100 per second.
  int passed_a = 0, passed_b = 0;
  for (int i = 0; i < 3000; ++i) {
    const auto now = t0 + std::chrono::milliseconds(i);
    passed_a += gate.pass(a, 7, now);
    passed_b += gate.pass(b, 7, now);  // another writer: its own bucket
  }
  EXPECT_NEAR(passed_a, 100 + 300, 2);
  EXPECT_EQ(passed_b, passed_a);
  EXPECT_TRUE(gate.pass(a, 8, t0 + 3s)) << "another robot: its own bucket";

  // A 100 Hz stream with up to 4 ms of jitter passes whole at 200 Hz.
  RateGate viewer(200);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> jitter(-4000, 4000);
  int passed = 0;
  for (int i = 0; i < 1000; ++i) {
    passed += viewer.pass(a, 0, t0 + std::chrono::microseconds(10000 * i + jitter(rng)));
  }
  EXPECT_EQ(passed, 1000);

  RateGate every(0);
  for (int i = 0; i < 100; ++i) EXPECT_TRUE(every.pass(a, 0, t0));
}

// ReaderOptions::max_rate_hz: a decimating reader gets a second's worth, then
// the rate, per robot; a plain reader beside it still gets every sample.
void decimates_by_rate(Bus& writer_bus, Bus& reader_bus) {
  const auto topic = topic_of<Ping>("rated", Qos::kStream);
  constexpr double kRate = 20;
  constexpr uint64_t kPerRobot = 400;
  std::mutex mutex;
  std::map<uint32_t, std::vector<uint64_t>> rated, all;
  auto collect = [&](auto& into) {
    return [&](const RawSample& s) {
      Ping p;
      ASSERT_TRUE(p.ParseFromArray(s.payload.data(), static_cast<int>(s.payload.size())));
      std::lock_guard<std::mutex> lock(mutex);
      into[p.robot_id()].push_back(p.seq());
    };
  };
  auto rated_reader = reader_bus.create_reader(topic, collect(rated), ReaderOptions{kRate});
  auto plain_reader = reader_bus.create_reader(topic, collect(all));
  Publisher<Ping> pub(writer_bus, topic);
  ASSERT_TRUE(pub.writer().wait_for_readers(2, 5s));
  ASSERT_TRUE(rated_reader->wait_for_writers(1, 5s));
  ASSERT_TRUE(plain_reader->wait_for_writers(1, 5s));
  const auto start = std::chrono::steady_clock::now();
  Ping p;
  for (uint64_t seq = 0; seq < kPerRobot; ++seq) {
    for (uint32_t robot = 0; robot < 2; ++robot) {
      p.set_robot_id(robot);
      p.set_seq(seq);
      ASSERT_TRUE(pub.publish(p));
    }
  }
  const double burst_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  // After a pause the bucket has tokens again: the last sample passes, and
  // since a reader gets a writer's samples in order, all before it are in.
  std::this_thread::sleep_for(std::chrono::milliseconds(static_cast<int>(3e3 / kRate)));
  for (uint32_t robot = 0; robot < 2; ++robot) {
    p.set_robot_id(robot);
    p.set_seq(kPerRobot);
    ASSERT_TRUE(pub.publish(p));
  }
  const auto last_in = [&](auto& got) {
    std::lock_guard<std::mutex> lock(mutex);
    return got[0].size() > 0 && got[0].back() == kPerRobot && got[1].size() > 0 &&
           got[1].back() == kPerRobot;
  };
  ASSERT_TRUE(wait_until([&] { return last_in(all); }, 10s));
  ASSERT_TRUE(wait_until([&] { return last_in(rated); }, 10s));
  std::lock_guard<std::mutex> lock(mutex);
  for (uint32_t robot = 0; robot < 2; ++robot) {
    EXPECT_EQ(all[robot].size(), kPerRobot + 1) << "robot " << robot;
    const auto& got = rated[robot];
    // The burst (kRate), what refilled while writing, and the last sample.
    EXPECT_GE(got.size(), static_cast<size_t>(kRate) + 1) << "robot " << robot;
    EXPECT_LE(got.size(), static_cast<size_t>(kRate * (1 + burst_s)) + 2)
        << "robot " << robot << ", " << burst_s << " s of writing";
    EXPECT_TRUE(std::is_sorted(got.begin(), got.end()));
    EXPECT_EQ(got.front(), 0u);
  }
}

TEST(MemoryBus, AReaderWithAMaximumRateGetsThatRatePerRobot) {
  auto bus = make_memory_bus();
  decimates_by_rate(*bus, *bus);
}

TEST(DdsBus, AReaderWithAMaximumRateGetsThatRatePerRobot) {
  auto a = dds_bus(kDomain(), "rated-writer");
  auto b = dds_bus(kDomain(), "rated-reader");
  decimates_by_rate(*a, *b);
}

TEST(DdsBus, AReaderRateMustBeFiniteAndNotNegative) {
  auto bus = dds_bus(kDomain(), "rated-bad");
  const auto topic = topic_of<Ping>("rated", Qos::kStream);
  for (double bad : {-1.0, std::nan(""), HUGE_VAL}) {
    EXPECT_THROW(bus->create_reader(
                     topic, [](const RawSample&) {}, ReaderOptions{bad}),
                 std::invalid_argument)
        << bad;
  }
}

void late_joiner_gets_latched_state(Bus& bus) {
  const auto topic = topic_of<Ping>("latched", Qos::kLatched);
  Publisher<Ping> pub(bus, topic);
  for (uint32_t robot = 0; robot < 3; ++robot) {
    for (uint64_t seq = 0; seq < 4; ++seq) {
      Ping p;
      p.set_robot_id(robot);
      p.set_seq(seq);
      pub.publish(p);
    }
  }
  Collected got;
  Subscriber<Ping> sub(bus, topic, [&](const Ping& p, const SampleInfo&) {
    std::lock_guard<std::mutex> lock(got.mutex);
    got.messages.push_back(p);
  });
  // The last sample of each robot, and nothing older.
  ASSERT_TRUE(wait_until([&] { return got.size() >= 3; }, 5s));
  std::lock_guard<std::mutex> lock(got.mutex);
  ASSERT_EQ(got.messages.size(), 3u);
  for (const auto& p : got.messages) EXPECT_EQ(p.seq(), 3u);
}

TEST(MemoryBus, LateJoinerGetsLastSamplePerRobot) {
  auto bus = make_memory_bus();
  late_joiner_gets_latched_state(*bus);
}

TEST(DdsBus, LateJoinerGetsLastSamplePerRobot) {
  auto bus = dds_bus(kDomain(), "latched");
  late_joiner_gets_latched_state(*bus);
}

TEST(DdsBus, KeyedTopicServesAFleetOf64Robots) {
  // Fast DDS allows 10 instances by default; the 11th robot's write would fail.
  auto a = dds_bus(kDomain(), "fleet-writer");
  auto b = dds_bus(kDomain(), "fleet-reader");
  const auto topic = topic_of<SensorSample>("sensors", Qos::kStream);
  std::atomic<int> received{0};
  std::vector<std::atomic<int>> per_robot(64);
  Subscriber<SensorSample> sub(*b, topic, [&](const SensorSample& s, const SampleInfo&) {
    per_robot.at(s.robot_id())++;
    received++;
  });
  Publisher<SensorSample> pub(*a, topic);
  ASSERT_TRUE(pub.writer().wait_for_readers(1, 5s));
  ASSERT_TRUE(sub.reader().wait_for_writers(1, 5s));
  for (uint64_t tick = 0; tick < 3; ++tick) {
    for (uint32_t robot = 0; robot < 64; ++robot) {
      SensorSample s;
      s.set_robot_id(robot);
      s.set_tick(tick);
      s.add_values(robot);
      ASSERT_TRUE(pub.publish(s)) << "robot " << robot;
    }
  }
  ASSERT_TRUE(wait_until([&] { return received == 64 * 3; }, 5s)) << received;
  for (const auto& n : per_robot) EXPECT_EQ(n, 3);
}

void exclusive_ownership_strongest_wins(Bus& bus_a, Bus& bus_b) {
  const auto topic = topic_of<Ping>("motors_like", Qos::kCommand, /*exclusive=*/true);
  std::mutex mutex;
  std::vector<uint64_t> seen;
  Subscriber<Ping> sub(bus_b, topic, [&](const Ping& p, const SampleInfo&) {
    std::lock_guard<std::mutex> lock(mutex);
    seen.push_back(p.seq());
  });
  auto weak = std::make_unique<Publisher<Ping>>(bus_a, topic, WriterOptions{10});
  auto strong = std::make_unique<Publisher<Ping>>(bus_a, topic, WriterOptions{20});
  ASSERT_TRUE(weak->writer().wait_for_readers(1, 5s));
  ASSERT_TRUE(strong->writer().wait_for_readers(1, 5s));
  Ping p;
  // Until the strong writer has written, ownership may sit with the weak one;
  // once both write, only the strong one's samples pass.
  for (int round = 0; round < 50; ++round) {
    p.set_seq(2000 + round);
    strong->publish(p);
    p.set_seq(1000 + round);
    weak->publish(p);
  }
  ASSERT_TRUE(wait_until(
      [&] {
        std::lock_guard<std::mutex> lock(mutex);
        return !seen.empty() && seen.back() == 2049;
      },
      5s));
  {
    std::lock_guard<std::mutex> lock(mutex);
    for (size_t i = seen.size() - 10; i < seen.size(); ++i) EXPECT_GE(seen[i], 2000u);
  }
  EXPECT_EQ(sub.reader().lost_writers(), 0u);
  // The strong writer leaves: the weak one takes over, and the reader counts the loss.
  strong.reset();
  ASSERT_TRUE(wait_until([&] { return sub.reader().lost_writers() == 1; }, 5s));
  EXPECT_EQ(sub.reader().matched_writers(), 1u);
  ASSERT_TRUE(wait_until(
      [&] {
        p.set_seq(3000);
        weak->publish(p);
        std::lock_guard<std::mutex> lock(mutex);
        return seen.back() == 3000;
      },
      5s));
}

TEST(MemoryBus, ExclusiveOwnershipStrongestWriterWinsAndFailsOver) {
  auto bus = make_memory_bus();
  exclusive_ownership_strongest_wins(*bus, *bus);
}

TEST(DdsBus, ExclusiveOwnershipStrongestWriterWinsAndFailsOver) {
  auto a = dds_bus(kDomain(), "owners");
  auto b = dds_bus(kDomain(), "sink");
  exclusive_ownership_strongest_wins(*a, *b);
}

void garbage_is_counted_and_good_messages_still_arrive(Bus& bus) {
  const auto topic = topic_of<Ping>("ping", Qos::kStream);
  std::atomic<int> good{0};
  Counters counters;
  Subscriber<Ping> sub(
      bus, topic, [&](const Ping&, const SampleInfo&) { good++; }, &counters);
  Publisher<Ping> pub(bus, topic);
  ASSERT_TRUE(pub.writer().wait_for_readers(1, 5s));
  ASSERT_TRUE(sub.reader().wait_for_writers(1, 5s));
  std::mt19937 rng(7);
  int garbage = 0;
  for (int i = 0; i < 20; ++i) {
    // 0xff bytes never form a valid protobuf (truncated varint tags).
    std::string junk(1 + rng() % 64, '\xff');
    ASSERT_TRUE(pub.writer().write_serialized(junk, 0, /*envelope=*/true));
    ++garbage;
    Ping ok;
    ok.set_seq(static_cast<uint64_t>(i));
    ASSERT_TRUE(pub.publish(ok));
  }
  ASSERT_TRUE(wait_until([&] { return good == 20 && sub.bad_payloads() == 20; }, 5s))
      << good << " good, " << sub.bad_payloads() << " bad";
  EXPECT_EQ(counters.snapshot().at("bad_payload.ping"), static_cast<uint64_t>(garbage));
}

TEST(MemoryBus, GarbageIsCountedAndGoodMessagesStillArrive) {
  auto bus = make_memory_bus();
  garbage_is_counted_and_good_messages_still_arrive(*bus);
}

TEST(DdsBus, GarbageIsCountedAndGoodMessagesStillArrive) {
  auto bus = dds_bus(kDomain(), "garbage");
  garbage_is_counted_and_good_messages_still_arrive(*bus);
}

// An exception out of a callback does not unwind into the bus thread (it
// aborted the controller on control_dt 1e6): counted, and the component's fault.
TEST(MemoryBus, AnExceptionInACallbackIsCountedAsTheComponentsFault) {
  auto bus = make_memory_bus();
  const auto topic = topic_of<SensorSample>("sensors", Qos::kStream);
  Counters counters;
  int delivered = 0;
  Subscriber<SensorSample> sub(
      *bus, topic,
      [&](const SensorSample& s, const SampleInfo&) {
        if (s.tick() == 1) throw std::invalid_argument("control_dt out of range");
        ++delivered;
      },
      &counters);
  Publisher<SensorSample> pub(*bus, topic);
  for (uint64_t tick = 0; tick < 3; ++tick) {
    SensorSample s;
    s.set_tick(tick);
    pub.publish(s);
  }
  EXPECT_EQ(delivered, 2);
  EXPECT_EQ(counters["callback_error.sensors"].load(), 1u);
  EXPECT_TRUE(counters.faulted());
  EXPECT_EQ(counters.fault(), "on a 'sensors' sample: control_dt out of range");
  EXPECT_EQ(counters["faults"].load(), 1u);
}

TEST(DdsBus, BytesWithoutEnvelopeAreFlaggedInvalid) {
  auto bus = dds_bus(kDomain(), "raw");
  const auto topic = topic_of<Ping>("ping", Qos::kStream);
  std::atomic<int> invalid{0};
  auto reader = bus->create_reader(topic, [&](const RawSample& raw) {
    if (!raw.valid) invalid++;
  });
  auto writer = bus->create_writer(topic);
  ASSERT_TRUE(writer->wait_for_readers(1, 5s));
  std::mt19937 rng(3);
  for (int i = 0; i < 10; ++i) {
    std::string junk(3 + rng() % 100, '\0');
    for (auto& c : junk) c = static_cast<char>(rng());
    junk[0] = '\x42';  // never a CDR encapsulation header
    ASSERT_TRUE(writer->write_serialized(junk, 0, /*envelope=*/false));
  }
  EXPECT_TRUE(wait_until([&] { return invalid == 10; }, 5s)) << invalid;
}

TEST(DdsBus, EightMegabyteMessageArrivesIntactAcrossParticipants) {
  auto a = dds_bus(kDomain(), "bulk-writer");
  auto b = dds_bus(kDomain(), "bulk-reader");
  const auto topic = topic_of<Matrix>("bulk", Qos::kBulk);
  Matrix sent;
  sent.set_rows(1024);
  sent.set_cols(1024);
  for (int i = 0; i < 1024 * 1024; ++i) sent.add_data(i * 0.5 - 7);
  ASSERT_GE(sent.ByteSizeLong(), 8u << 20);
  std::atomic<bool> arrived{false};
  Matrix got;
  Subscriber<Matrix> sub(*b, topic, [&](const Matrix& m, const SampleInfo&) {
    got = m;
    arrived = true;
  });
  Publisher<Matrix> pub(*a, topic);
  ASSERT_TRUE(pub.writer().wait_for_readers(1, 5s));
  ASSERT_TRUE(pub.publish(sent));
  ASSERT_TRUE(wait_until([&] { return arrived.load(); }, 20s));
  ASSERT_EQ(got.data_size(), sent.data_size());
  for (int i = 0; i < sent.data_size(); ++i) ASSERT_EQ(got.data(i), sent.data(i)) << i;
}

TEST(DdsBus, DiscoveryReportsRemoteEndpoints) {
  auto a = dds_bus(kDomain(), "announcer");
  auto b = dds_bus(kDomain(), "observer");
  const auto topic = topic_of<SensorSample>("sensors", Qos::kStream);
  Publisher<SensorSample> pub(*a, topic);
  EXPECT_TRUE(wait_until(
      [&] {
        for (const auto& e : b->discovered_endpoints()) {
          if (e.topic == "sensors" && e.is_writer && e.type == "direx.SensorSample" && e.keyed &&
              e.participant_name == "announcer") {
            return true;
          }
        }
        return false;
      },
      5s));
}

TEST(MemoryBus, RejectsSecondTypeOnOneTopic) {
  auto bus = make_memory_bus();
  Publisher<Ping> p(*bus, topic_of<Ping>("t", Qos::kStream));
  EXPECT_THROW(Publisher<Matrix>(*bus, topic_of<Matrix>("t", Qos::kStream)), std::invalid_argument);
}

}  // namespace
}  // namespace direx
