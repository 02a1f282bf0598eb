// Timed benchmark of the recorder on Fast DDS (one host, loopback/SHM):
// a publisher process sends small SensorSamples at a target rate to two
// subscriber processes at once: `direx-monitor record` (decodes metrics and
// writes MCAP) and `direx-monitor topic hz` (raw DDS receive, no decoding,
// no file). Prints one JSON line per run with the recorded and the raw
// receive counts and rates, drops (tick gaps in the recording), and the CPU
// use of each process over its lifetime.
//
// The publisher writes in synchronous publish mode (one datagram per sample,
// as a lock-step loop does), in asynchronous mode (several samples per
// datagram), or both, interleaved run by run.
//
//   monitor_throughput_bench [--rate 50000] [--count 500000] [--domain 90] [--runs 1]
//                            [--mode sync|async|both]
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "monitor/mcap_reader.h"
#include "services/runtime/process.h"

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string Slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<json> JsonLines(const std::string& text) {
  std::vector<json> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) {
    json j = json::parse(line, nullptr, false);
    if (!j.is_discarded()) out.push_back(j);
  }
  return out;
}

// Waits for the exit (a run takes seconds; ten minutes means it hung) and
// returns the child's CPU time.
double WaitCpuSeconds(direx::Process& p) {
  if (!p.wait_exit(std::chrono::minutes(10))) {
    p.signal(SIGKILL);
    p.wait_exit(std::chrono::seconds(5));
  }
  return p.cpu_seconds().value_or(0.0);
}

}  // namespace

int main(int argc, char** argv) {
  double rate = 50000;
  std::uint64_t count = 500000;
  int domain = 90, runs = 1;
  std::string mode = "both";
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--rate")
      rate = std::atof(argv[i + 1]);
    else if (a == "--count")
      count = std::strtoull(argv[i + 1], nullptr, 10);
    else if (a == "--domain")
      domain = std::atoi(argv[i + 1]);
    else if (a == "--runs")
      runs = std::atoi(argv[i + 1]);
    else if (a == "--mode" &&
             (std::string(argv[i + 1]) == "sync" || std::string(argv[i + 1]) == "async" ||
              std::string(argv[i + 1]) == "both"))
      mode = argv[i + 1];
    else {
      std::cerr << "usage: monitor_throughput_bench [--rate HZ] [--count N] [--domain D] [--runs R]"
                   " [--mode sync|async|both]\n";
      return 2;
    }
  }
  const fs::path bin = fs::path(argv[0]).parent_path().parent_path() / "bin";
  const std::string d = std::to_string(domain);
  std::vector<bool> modes;  // asynchronous?
  if (mode != "async") modes.push_back(false);
  if (mode != "sync") modes.push_back(true);
  for (int run = 0; run < runs * static_cast<int>(modes.size()); ++run) {
    const bool async = modes[static_cast<size_t>(run) % modes.size()];
    const fs::path dir =
        fs::temp_directory_path() /
        ("direx_monitor_bench_" + std::to_string(getpid()) + "_" + std::to_string(run));
    fs::remove_all(dir);
    fs::create_directories(dir);
    direx::Process recorder(
        (bin / "direx-monitor").string(),
        {"record", "--run-dir", (dir / "run").string(), "--topics", "sensors", "--domain", d});
    direx::Process hz(
        (bin / "direx-monitor").string(),
        {"topic", "hz", "sensors", "--json", "--window", "0.5", "--wait", "30", "--domain", d});
    std::vector<std::string> publisher_args = {
        "--count",    std::to_string(count), "--rate", std::to_string(rate), "--batch", "50",
        "--no-state", "--wait-readers",      "2",      "--domain",           d};
    if (async) publisher_args.push_back("--async");
    direx::Process publisher((bin / "direx-monitor-test-publisher").string(), publisher_args);
    const double publisher_cpu = WaitCpuSeconds(publisher);
    // Let the last window of hz close, then stop both subscribers.
    std::this_thread::sleep_for(std::chrono::milliseconds(1200));
    recorder.signal(SIGTERM);
    hz.signal(SIGTERM);
    const double recorder_cpu = WaitCpuSeconds(recorder);
    const double hz_cpu = WaitCpuSeconds(hz);

    const auto pub = JsonLines(publisher.stdout_text());
    const auto rec = JsonLines(recorder.stdout_text());
    const auto hz_lines = JsonLines(hz.stdout_text());
    if (pub.empty() || rec.empty() || hz_lines.empty()) {
      std::cerr << "a process printed nothing:\n"
                << publisher.describe() << "\n"
                << recorder.describe() << "\n"
                << hz.describe() << std::endl;
      return 1;
    }
    const json summary = json::parse(Slurp(dir / "run/summary.json"));
    std::uint64_t recorded = 0;
    // The writer's DDS sequence numbers: 1..sent when nothing is missing.
    std::uint32_t first_sequence = UINT32_MAX, last_sequence = 0;
    direx::monitor::mcap::Reader reader((dir / "run/recording.mcap").string());
    const auto scan =
        reader.Scan([&](const direx::monitor::mcap::Channel& c, const direx::monitor::mcap::Schema*,
                        const direx::monitor::mcap::MessageView& m) {
          if (c.topic != "sensors") return;
          ++recorded;
          first_sequence = std::min(first_sequence, m.sequence);
          last_sequence = std::max(last_sequence, m.sequence);
        });
    const double seconds = pub.back()["seconds"].get<double>();
    const std::uint64_t sent = pub.back()["sent"].get<std::uint64_t>();
    const std::uint64_t raw = hz_lines.back()["total"].get<std::uint64_t>();
    json out = {
        {"publish_mode", async ? "async" : "sync"},
        {"target_rate_hz", rate},
        {"sent", sent},
        {"publish_seconds", seconds},
        {"offered_rate_hz", static_cast<double>(sent) / seconds},
        {"recorded", recorded},
        {"recording_complete", scan.complete},
        {"recorded_sequences", {first_sequence, last_sequence}},
        {"recorded_rate_hz", static_cast<double>(recorded) / seconds},
        {"recorder_dropped_tick_gaps", summary["topics"]["sensors"]["dropped"]},
        {"recorder_dds_sequence_gaps", summary["topics"]["sensors"]["sequence_gaps"]},
        {"raw_received", raw},
        {"raw_rate_hz", static_cast<double>(raw) / seconds},
        {"recorder_cpu_s", recorder_cpu},
        {"recorder_cpu_percent_of_publish_time", 100.0 * recorder_cpu / seconds},
        {"raw_receiver_cpu_s", hz_cpu},
        {"publisher_cpu_s", publisher_cpu},
        {"recorder_cpu_us_per_msg", 1e6 * recorder_cpu / static_cast<double>(recorded)},
        {"raw_receiver_cpu_us_per_msg", 1e6 * hz_cpu / static_cast<double>(raw)},
        {"publisher_cpu_us_per_msg", 1e6 * publisher_cpu / static_cast<double>(sent)},
        {"recording_bytes", fs::file_size(dir / "run/recording.mcap")},
    };
    std::cout << out.dump() << std::endl;
    fs::remove_all(dir);
  }
  return 0;
}
