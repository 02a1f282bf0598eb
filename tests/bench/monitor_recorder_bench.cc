// Recorder cost without DDS (Google Benchmark): the MCAP writer alone, the
// metrics collector alone, and the whole recorder fed by the in-memory bus
// (publisher -> bus -> recorder: metrics decode + MCAP write), all with the
// small SensorSample of the DDS throughput benchmark.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include "direx/idl/sensor.pb.h"
#include "monitor/mcap_writer.h"
#include "monitor/metrics.h"
#include "monitor/proto_schema.h"
#include "monitor/recorder.h"
#include "services/runtime/memory_bus.h"
#include "services/runtime/topic.h"

namespace {

namespace fs = std::filesystem;
using namespace direx;
using namespace direx::monitor;

SensorSample Sample(std::uint64_t tick) {
  SensorSample s;
  s.set_robot_id(0);
  s.set_tick(tick);
  for (int k = 0; k < 4; ++k) s.add_values(0.1 * k);
  s.mutable_task()->mutable_position()->set_x(1);
  s.mutable_task()->mutable_position()->set_y(2);
  s.set_publish_time_ns(1);
  return s;
}

fs::path Tmp(const char* name) {
  return fs::temp_directory_path() /
         (std::string("direx_bench_") + std::to_string(getpid()) + name);
}

void BM_McapWrite(benchmark::State& state) {
  const fs::path path = Tmp("_write.mcap");
  mcap::Writer writer(path.string());
  const auto channel =
      writer.AddChannel(writer.AddSchema("direx.SensorSample", "protobuf",
                                         FileDescriptorSetFor(SensorSample::descriptor())),
                        "sensors", "protobuf");
  const std::string payload = Sample(7).SerializeAsString();
  std::uint64_t t = 0;
  for (auto _ : state) {
    ++t;
    writer.Write(channel, 0, t, t, payload);
  }
  writer.Close();
  state.SetItemsProcessed(state.iterations());
  state.counters["payload_bytes"] = static_cast<double>(payload.size());
  fs::remove(path);
}
BENCHMARK(BM_McapWrite);

void BM_MetricsAdd(benchmark::State& state) {
  MetricsCollector metrics;
  // Consecutive ticks, so that no drop is counted; serialized beforehand.
  std::vector<std::string> payloads(1 << 12);
  std::uint64_t tick = 0;
  for (auto _ : state) {
    const std::size_t i = tick % payloads.size();
    if (tick < payloads.size()) {
      state.PauseTiming();
      payloads[i] = Sample(tick).SerializeAsString();
      state.ResumeTiming();
    }
    ReceivedMessage m{"sensors",        "direx.SensorSample", 1'000'000 * tick,
                      1'000'000 * tick, payloads[i],          true};
    metrics.Add(m);
    ++tick;
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["dropped"] = static_cast<double>(metrics.topics().at("sensors").dropped);
}
BENCHMARK(BM_MetricsAdd);

void BM_RecorderOnMemoryBus(benchmark::State& state) {
  const fs::path dir = Tmp("_recorder");
  fs::create_directories(dir);
  auto bus = make_memory_bus();
  Publisher<SensorSample> sensors(*bus, topic_of<SensorSample>("sensors", Qos::kStream));
  RecorderOptions o;
  o.recording_path = (dir / "recording.mcap").string();
  o.metrics_path = (dir / "metrics.csv").string();
  Recorder recorder(*bus, o);
  recorder.WaitForTopics(1, std::chrono::seconds(5));
  SensorSample s = Sample(0);
  std::uint64_t tick = 0;
  for (auto _ : state) {
    s.set_tick(tick++);
    sensors.publish(s);  // delivered synchronously to the recorder
  }
  recorder.Stop();
  const auto stats = recorder.stats();
  state.SetItemsProcessed(state.iterations());
  state.counters["written"] = static_cast<double>(stats.written);
  fs::remove_all(dir);
}
BENCHMARK(BM_RecorderOnMemoryBus);

// Baseline of the one above: the same publish and bus delivery to a raw
// reader that does nothing, so the difference is the recorder's cost.
void BM_RawReaderOnMemoryBus(benchmark::State& state) {
  auto bus = make_memory_bus();
  const auto topic = topic_of<SensorSample>("sensors", Qos::kStream);
  Publisher<SensorSample> sensors(*bus, topic);
  std::uint64_t received = 0;
  auto reader = bus->create_reader(topic, [&](const RawSample&) { ++received; });
  SensorSample s = Sample(0);
  std::uint64_t tick = 0;
  for (auto _ : state) {
    s.set_tick(tick++);
    sensors.publish(s);
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["received"] = static_cast<double>(received);
}
BENCHMARK(BM_RawReaderOnMemoryBus);

}  // namespace

BENCHMARK_MAIN();
