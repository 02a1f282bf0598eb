// direx-demo-ping: sends demo.messages pings, each after the previous one's
// answer came back, checks every answer (once, in order, intact) and prints a
// JSON summary with round-trip percentiles on stdout.
#include <algorithm>
#include <condition_variable>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>

#include "direx/idl/demo.pb.h"
#include "services/demo/checksum.h"
#include "services/runtime/service.h"

namespace {

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<size_t>(p * static_cast<double>(v.size())))];
}

}  // namespace

int main(int argc, char** argv) {
  direx::Service service("direx-demo-ping",
                         "Sends pings and times the answers of direx-demo-pong (runtime demo).");
  bool linger = false;
  uint32_t warmup = 0;
  double reply_timeout_s = 10;
  service.cli().add_flag("--linger", linger, "After the last answer, keep running until stopped");
  service.cli().add_option("--warmup", warmup, "Round trips before timing starts");
  service.cli().add_option("--reply-timeout", reply_timeout_s, "Seconds to wait for each answer");
  service.declare(direx::publishes<direx::Ping>("ping", direx::Qos::kStream, 0, "requests"));
  service.declare(direx::subscribes<direx::Ping>("pong", direx::Qos::kStream, 0, "answers"));
  return service.run(argc, argv, [&](direx::ServiceContext& ctx) {
    const auto& demo = ctx.spec().demo();
    std::mutex mutex;
    std::condition_variable answered;
    uint64_t last_answer = UINT64_MAX, received = 0, duplicates = 0, out_of_order = 0, corrupt = 0;
    auto pong =
        ctx.subscriber<direx::Ping>("pong", [&](const direx::Ping& p, const direx::SampleInfo&) {
          std::lock_guard<std::mutex> lock(mutex);
          ++received;
          const uint64_t expected = last_answer + 1;  // wraps to 0 for the first
          if (last_answer != UINT64_MAX && p.seq() <= last_answer) {
            ++duplicates;
            return;
          }
          if (p.seq() != expected) ++out_of_order;
          if (direx::fnv1a(p.payload()) != p.checksum()) ++corrupt;
          last_answer = p.seq();
          answered.notify_all();
        });
    auto ping = ctx.publisher<direx::Ping>("ping");

    // Discovery, both ways, with a deadline.
    const auto deadline =
        std::chrono::milliseconds(static_cast<int64_t>(demo.discovery_timeout_s() * 1000));
    if (!ping->writer().wait_for_readers(1, deadline) ||
        !pong->reader().wait_for_writers(1, deadline)) {
      ctx.log().error("no direx-demo-pong answered on domain {} within {} s",
                      ctx.spec().domain_id(), demo.discovery_timeout_s());
      return 1;
    }
    ctx.set_state(direx::Health::READY);

    std::mt19937_64 rng(ctx.spec().seed());
    std::string payload(demo.payload_bytes(), '\0');
    for (auto& c : payload) c = static_cast<char>(rng());
    direx::Ping p;
    p.set_payload(payload);
    p.set_checksum(direx::fnv1a(payload));

    const uint64_t total = static_cast<uint64_t>(demo.messages()) + warmup;
    std::vector<double> rtt_us;
    rtt_us.reserve(demo.messages());
    uint64_t lost = 0;
    const auto period = demo.rate_hz() > 0 ? std::chrono::duration<double>(1.0 / demo.rate_hz())
                                           : std::chrono::duration<double>(0);
    auto next_send = std::chrono::steady_clock::now();
    for (uint64_t seq = 0; seq < total && !ctx.stop_requested(); ++seq) {
      p.set_seq(seq);
      const auto sent = std::chrono::steady_clock::now();
      p.set_send_time_ns(static_cast<uint64_t>(direx::wall_time_ns()));
      ping->publish(p);
      std::unique_lock<std::mutex> lock(mutex);
      if (!answered.wait_for(lock, std::chrono::duration<double>(reply_timeout_s),
                             [&] { return last_answer == seq; })) {
        ++lost;
        ctx.log().warn("no answer to ping {} within {} s", seq, reply_timeout_s);
        continue;
      }
      if (seq >= warmup) {
        rtt_us.push_back(
            std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - sent)
                .count());
      }
      lock.unlock();
      if (period.count() > 0) {
        next_send += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
        std::this_thread::sleep_until(next_send);
      }
    }
    nlohmann::json summary;
    {
      std::lock_guard<std::mutex> lock(mutex);
      summary = {{"sent", total},
                 {"received", received},
                 {"lost", lost},
                 {"duplicates", duplicates},
                 {"out_of_order", out_of_order},
                 {"corrupt", corrupt},
                 {"bad_payloads", pong->bad_payloads()},
                 {"payload_bytes", demo.payload_bytes()},
                 {"rtt_us",
                  {{"p50", percentile(rtt_us, 0.5)},
                   {"p90", percentile(rtt_us, 0.9)},
                   {"p99", percentile(rtt_us, 0.99)},
                   {"max", percentile(rtt_us, 1.0)}}}};
    }
    std::cout << summary.dump() << std::endl;
    if (linger) ctx.wait_for_stop();
    return lost == 0 && corrupt == 0 && duplicates == 0 && out_of_order == 0 ? 0 : 1;
  });
}
