// Transport benchmark (not a test): round-trip latency of a small message
// between two processes over DDS through the direx runtime, beside a plain
// Fast DDS ping-pong with the same transports, measured in the same run and
// interleaved; the in-memory bus round trip; and one-way throughput.
//
//   build/bench/transport_bench [--rounds 10000] [--repeats 3] [--security-dir DIR]
//
// Prints a Markdown table for docs/BENCHMARKS.md.
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstring>
#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TopicDataType.hpp>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "direx/idl/demo.pb.h"
#include "services/runtime/memory_bus.h"
#include "services/runtime/topic.h"
#include "tests/support/process.h"

namespace {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;
using Clock = std::chrono::steady_clock;

struct Stats {
  double p50 = 0, p99 = 0;
};

Stats stats_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  if (v.empty()) return {};
  return {v[v.size() / 2], v[std::min(v.size() - 1, v.size() * 99 / 100)]};
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

// ---------------------------------------------------------------- plain Fast DDS

// A fixed 64-byte sample with memcpy serialization: the least a DDS type can do.
struct PlainSample {
  uint64_t seq = 0;
  char bytes[56] = {};
};

class PlainType : public dds::TopicDataType {
 public:
  PlainType() {
    setName("bench::PlainSample");
    m_typeSize = sizeof(PlainSample) + 4;
    m_isGetKeyDefined = false;
    auto_fill_type_object(false);
    auto_fill_type_information(false);
  }
  bool serialize(void* data, rtps::SerializedPayload_t* payload) override {
    payload->data[0] = 0;
    payload->data[1] = 1;
    payload->data[2] = payload->data[3] = 0;
    std::memcpy(payload->data + 4, data, sizeof(PlainSample));
    payload->length = sizeof(PlainSample) + 4;
    payload->encapsulation = CDR_LE;
    return true;
  }
  bool deserialize(rtps::SerializedPayload_t* payload, void* data) override {
    if (payload->length < sizeof(PlainSample) + 4) return false;
    std::memcpy(data, payload->data + 4, sizeof(PlainSample));
    return true;
  }
  std::function<uint32_t()> getSerializedSizeProvider(void*) override {
    return [] { return static_cast<uint32_t>(sizeof(PlainSample) + 4); };
  }
  void* createData() override { return new PlainSample(); }
  void deleteData(void* d) override { delete static_cast<PlainSample*>(d); }
  bool getKey(void*, rtps::InstanceHandle_t*, bool) override { return false; }
};

// The same transports as a direx participant: SHM + UDPv4 on loopback.
dds::DomainParticipantQos plain_participant_qos(bool shm) {
  dds::DomainParticipantQos qos = dds::PARTICIPANT_QOS_DEFAULT;
  qos.transport().use_builtin_transports = false;
  if (shm)
    qos.transport().user_transports.push_back(
        std::make_shared<eprosima::fastdds::rtps::SharedMemTransportDescriptor>());
  auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
  udp->interfaceWhiteList.emplace_back("127.0.0.1");
  qos.transport().user_transports.push_back(udp);
  return qos;
}

class PlainEndpoint : public dds::DataReaderListener {
 public:
  PlainEndpoint(int domain, bool shm, const std::string& out_topic, const std::string& in_topic) {
    participant_ = dds::DomainParticipantFactory::get_instance()->create_participant(
        domain, plain_participant_qos(shm));
    dds::TypeSupport type(new PlainType());
    type.register_type(participant_);
    auto* out = participant_->create_topic(out_topic, type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    auto* in = participant_->create_topic(in_topic, type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
    dds::DataWriterQos wq = dds::DATAWRITER_QOS_DEFAULT;
    wq.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
    wq.durability().kind = dds::VOLATILE_DURABILITY_QOS;
    wq.history().depth = 1;
    wq.publish_mode().kind = dds::SYNCHRONOUS_PUBLISH_MODE;
    writer_ =
        participant_->create_publisher(dds::PUBLISHER_QOS_DEFAULT)->create_datawriter(out, wq);
    dds::DataReaderQos rq = dds::DATAREADER_QOS_DEFAULT;
    rq.reliability().kind = dds::RELIABLE_RELIABILITY_QOS;
    rq.history().depth = 1;
    reader_ = participant_->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT)
                  ->create_datareader(in, rq, this);
  }
  ~PlainEndpoint() override {
    participant_->delete_contained_entities();
    dds::DomainParticipantFactory::get_instance()->delete_participant(participant_);
  }
  void on_data_available(dds::DataReader* reader) override {
    PlainSample s;
    dds::SampleInfo info;
    while (reader->take_next_sample(&s, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      if (echo_) {
        writer_->write(&s);
      } else {
        std::lock_guard<std::mutex> lock(mutex_);
        last_ = s.seq;
        cv_.notify_all();
      }
    }
  }
  void on_subscription_matched(dds::DataReader*,
                               const dds::SubscriptionMatchedStatus& st) override {
    std::lock_guard<std::mutex> lock(mutex_);
    matched_ = st.current_count;
    cv_.notify_all();
  }
  bool echo_ = false;
  dds::DataWriter* writer_ = nullptr;
  dds::DataReader* reader_ = nullptr;
  std::mutex mutex_;
  std::condition_variable cv_;
  uint64_t last_ = UINT64_MAX;
  int matched_ = 0;

 private:
  dds::DomainParticipant* participant_ = nullptr;
};

int plain_pong(int domain, bool shm) {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  PlainEndpoint pong(domain, shm, "plain_pong", "plain_ping");
  pong.echo_ = true;
  std::cout << "ready" << std::endl;
  int sig = 0;
  sigwait(&set, &sig);
  return 0;
}

std::vector<double> plain_ping(int domain, bool shm, int rounds, int warmup) {
  PlainEndpoint ping(domain, shm, "plain_ping", "plain_pong");
  {
    std::unique_lock<std::mutex> lock(ping.mutex_);
    ping.cv_.wait_for(lock, std::chrono::seconds(10), [&] { return ping.matched_ > 0; });
  }
  // Also wait for the pong side to match our writer.
  dds::PublicationMatchedStatus st;
  for (int i = 0;
       i < 10000 && (ping.writer_->get_publication_matched_status(st), st.current_count == 0);
       ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  std::vector<double> rtt;
  PlainSample s;
  for (int i = 0; i < rounds + warmup; ++i) {
    s.seq = static_cast<uint64_t>(i);
    const auto t0 = Clock::now();
    ping.writer_->write(&s);
    std::unique_lock<std::mutex> lock(ping.mutex_);
    if (!ping.cv_.wait_for(lock, std::chrono::seconds(5), [&] { return ping.last_ == s.seq; }))
      continue;
    if (i >= warmup)
      rtt.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
  }
  return rtt;
}

// ---------------------------------------------------------------- direx

// With `security_dir`, both ends use DDS Security (the "demo" identity of
// `direx security init`, docs/security.md): authenticated, access-controlled,
// every message encrypted.
Stats direx_dds(const std::string& bin_dir, int domain, bool shm, int rounds, int warmup,
                const std::string& security_dir = "") {
  std::vector<std::string> common = {"--domain", std::to_string(domain), "--log-level", "warn"};
  if (!shm) common.insert(common.end(), {"--set", "network.disable_shm=true"});
  if (!security_dir.empty()) {
    common.insert(common.end(),
                  {"--set", "security.enabled=true", "--set", "security.dir=" + security_dir});
  }
  direx::testing::Process pong(bin_dir + "/direx-demo-pong", common);
  auto args = common;
  args.insert(args.end(), {"--set", "demo.messages=" + std::to_string(rounds), "--warmup",
                           std::to_string(warmup)});
  direx::testing::Process ping(bin_dir + "/direx-demo-ping", args);
  ping.wait_exit(std::chrono::minutes(5));
  pong.signal(SIGTERM);
  pong.wait_exit(std::chrono::seconds(5));
  const auto j = nlohmann::json::parse(ping.stdout_text());
  return {j["rtt_us"]["p50"], j["rtt_us"]["p99"]};
}

Stats memory_bus_rtt(int rounds) {
  auto bus = direx::make_memory_bus();
  direx::Publisher<direx::Ping> pong_pub(*bus,
                                         direx::topic_of<direx::Ping>("pong", direx::Qos::kStream));
  direx::Subscriber<direx::Ping> pong_sub(
      *bus, direx::topic_of<direx::Ping>("ping", direx::Qos::kStream),
      [&](const direx::Ping& p, const direx::SampleInfo&) { pong_pub.publish(p); });
  uint64_t last = UINT64_MAX;
  direx::Subscriber<direx::Ping> ping_sub(
      *bus, direx::topic_of<direx::Ping>("pong", direx::Qos::kStream),
      [&](const direx::Ping& p, const direx::SampleInfo&) { last = p.seq(); });
  direx::Publisher<direx::Ping> ping_pub(*bus,
                                         direx::topic_of<direx::Ping>("ping", direx::Qos::kStream));
  direx::Ping p;
  p.set_payload(std::string(64, 'x'));
  std::vector<double> rtt;
  rtt.reserve(static_cast<size_t>(rounds));
  for (int i = 0; i < rounds; ++i) {
    p.set_seq(static_cast<uint64_t>(i));
    const auto t0 = Clock::now();
    ping_pub.publish(p);
    if (last != p.seq()) std::abort();  // delivery is synchronous
    rtt.push_back(std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
  }
  return stats_of(rtt);
}

// One-way throughput of 64-byte pings, reliable stream QoS, for `seconds`.
double memory_bus_throughput(double seconds) {
  auto bus = direx::make_memory_bus();
  uint64_t got = 0;
  direx::Subscriber<direx::Ping> sub(*bus, direx::topic_of<direx::Ping>("t", direx::Qos::kStream),
                                     [&](const direx::Ping&, const direx::SampleInfo&) { ++got; });
  direx::Publisher<direx::Ping> pub(*bus, direx::topic_of<direx::Ping>("t", direx::Qos::kStream));
  direx::Ping p;
  p.set_payload(std::string(64, 'x'));
  const auto end = Clock::now() + std::chrono::duration<double>(seconds);
  uint64_t sent = 0;
  while (Clock::now() < end) {
    for (int i = 0; i < 100; ++i) pub.publish(p), ++sent;
  }
  return static_cast<double>(got) / seconds;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("direx transport benchmark: direx over DDS vs plain Fast DDS vs in-memory bus",
               "transport_bench");
  int rounds = 10000, repeats = 3, warmup = 500, domain = 90;
  std::string plain_pong_mode;
  bool shm_flag = true;
  std::string bin_dir = DIREX_DEFAULT_BIN_DIR;
  app.add_option("--rounds", rounds, "Timed round trips per measurement");
  app.add_option("--repeats", repeats, "Interleaved repetitions of each DDS measurement");
  app.add_option("--warmup", warmup, "Untimed round trips first");
  app.add_option("--domain", domain, "First DDS domain id used (4 consecutive ids)");
  app.add_option("--bin-dir", bin_dir, "Where direx-demo-ping/pong are");
  app.add_option("--plain-pong", plain_pong_mode, "(internal) run a plain Fast DDS pong: shm|udp");
  std::string security_dir;
  app.add_option("--security-dir", security_dir,
                 "Also measure the direx pair with DDS Security, with the files of `direx "
                 "security init DIR`, interleaved with the rest");
  CLI11_PARSE(app, argc, argv);
  if (!plain_pong_mode.empty()) return plain_pong(domain, plain_pong_mode == "shm");
  (void)shm_flag;

  struct Row {
    std::string name;
    std::vector<double> p50, p99;
  };
  std::vector<Row> rows = {{"plain Fast DDS, SHM + UDP loopback", {}, {}},
                           {"direx runtime, SHM + UDP loopback", {}, {}},
                           {"plain Fast DDS, UDP loopback only", {}, {}},
                           {"direx runtime, UDP loopback only", {}, {}},
                           {"direx runtime + DDS Security, SHM + UDP loopback", {}, {}},
                           {"direx runtime + DDS Security, UDP loopback only", {}, {}}};
  if (security_dir.empty()) rows.resize(4);
  for (int r = 0; r < repeats; ++r) {
    for (int variant = 0; variant < 2; ++variant) {
      const bool shm = variant == 0;
      const int d = domain + 2 * variant;
      {
        std::cerr << "repeat " << r + 1 << "/" << repeats << ": plain Fast DDS ("
                  << (shm ? "shm" : "udp") << ")\n";
        direx::testing::Process pong(
            argv[0], {"--plain-pong", shm ? "shm" : "udp", "--domain", std::to_string(d)});
        pong.wait_for_stdout("ready", std::chrono::seconds(10));
        const Stats s = stats_of(plain_ping(d, shm, rounds, warmup));
        pong.signal(SIGTERM);
        pong.wait_exit(std::chrono::seconds(5));
        rows[2 * variant].p50.push_back(s.p50);
        rows[2 * variant].p99.push_back(s.p99);
      }
      {
        std::cerr << "repeat " << r + 1 << "/" << repeats << ": direx (" << (shm ? "shm" : "udp")
                  << ")\n";
        const Stats s = direx_dds(bin_dir, d + 1, shm, rounds, warmup);
        rows[2 * variant + 1].p50.push_back(s.p50);
        rows[2 * variant + 1].p99.push_back(s.p99);
      }
      if (!security_dir.empty()) {
        std::cerr << "repeat " << r + 1 << "/" << repeats << ": direx + DDS Security ("
                  << (shm ? "shm" : "udp") << ")\n";
        const Stats s = direx_dds(bin_dir, d + 1, shm, rounds, warmup, security_dir);
        rows[4 + variant].p50.push_back(s.p50);
        rows[4 + variant].p99.push_back(s.p99);
      }
    }
  }
  const Stats mem = memory_bus_rtt(std::max(rounds, 100000));
  const double mem_tp = memory_bus_throughput(2.0);

  std::cout << "| round trip, 64 B payload, two processes | p50 µs (median of " << repeats
            << ") | p99 µs | p50 runs |\n|---|---|---|---|\n";
  for (const auto& row : rows) {
    std::string runs;
    for (double v : row.p50)
      runs += (runs.empty() ? "" : ", ") + std::to_string(static_cast<int>(v));
    std::cout << "| " << row.name << " | " << median(row.p50) << " | " << median(row.p99) << " | "
              << runs << " |\n";
  }
  std::cout << "\nratio direx / plain, SHM + UDP: " << median(rows[1].p50) / median(rows[0].p50)
            << "; UDP only: " << median(rows[3].p50) / median(rows[2].p50) << "\n";
  if (!security_dir.empty()) {
    std::cout << "ratio direx + DDS Security / direx, SHM + UDP: "
              << median(rows[4].p50) / median(rows[1].p50)
              << "; UDP only: " << median(rows[5].p50) / median(rows[3].p50) << "\n";
  }
  std::cout << "in-memory bus round trip (one process): p50 " << mem.p50 << " µs, p99 " << mem.p99
            << " µs\n";
  std::cout << "in-memory bus one-way throughput: " << mem_tp << " msg/s\n";
  return 0;
}
