// direx-demo-pong: answers every Ping on `ping` with the same message on
// `pong`, checking on the way that pings arrive once, in order and intact.
// On exit it prints a JSON summary line on stdout.
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>

#include "direx/idl/demo.pb.h"
#include "services/demo/checksum.h"
#include "services/runtime/service.h"

int main(int argc, char** argv) {
  direx::Service service("direx-demo-pong", "Answers every ping on `pong` (runtime demo).");
  service.declare(direx::subscribes<direx::Ping>("ping", direx::Qos::kStream, 0, "requests"));
  service.declare(direx::publishes<direx::Ping>("pong", direx::Qos::kStream, 0, "answers"));
  return service.run(argc, argv, [](direx::ServiceContext& ctx) {
    auto pong = ctx.publisher<direx::Ping>("pong");
    uint64_t received = 0, duplicates = 0, out_of_order = 0, corrupt = 0;
    std::map<direx::Guid, uint64_t> next_seq;  // per writer: pings restart with a new ping process
    auto& answered = ctx.counters()["answered"];
    auto ping = ctx.subscriber<direx::Ping>(
        "ping", [&](const direx::Ping& p, const direx::SampleInfo& info) {
          ++received;
          uint64_t& expected = next_seq[info.writer];
          if (p.seq() < expected) {
            ++duplicates;
          } else {
            if (p.seq() > expected) ++out_of_order;
            expected = p.seq() + 1;
          }
          if (direx::fnv1a(p.payload()) != p.checksum()) ++corrupt;
          pong->publish(p);
          ++answered;
        });
    ctx.set_state(direx::Health::READY);
    ctx.wait_for_stop();
    const nlohmann::json summary = {{"received", received},
                                    {"duplicates", duplicates},
                                    {"out_of_order", out_of_order},
                                    {"corrupt", corrupt},
                                    {"bad_payloads", ping->bad_payloads()}};
    ping.reset();
    std::cout << summary.dump() << std::endl;
    return 0;
  });
}
