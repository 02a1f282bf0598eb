// A deliberately slow joiner for the start-barrier test: it reports READY at
// once but creates its `sensors` reader only after --delay-ms, and at the stop
// prints how many distinct ticks it received, the first and the last.
#include <chrono>
#include <iostream>
#include <set>
#include <thread>

#include "direx/idl/sensor.pb.h"
#include "services/runtime/service.h"

int main(int argc, char** argv) {
  using namespace direx;
  Service service("direx-test-slow-reader",
                  "Joins late: creates its sensors reader after a delay.");
  int delay_ms = 3000;
  service.cli().add_option("--delay-ms", delay_ms, "Delay before the reader exists");
  service.declare(subscribes<SensorSample>("sensors", Qos::kStream, 100, "counted"));
  return service.run(argc, argv, [&](ServiceContext& ctx) {
    ctx.set_state(Health::READY);
    // The fault under test: not a synchronisation.
    ctx.wait_for_stop(std::chrono::milliseconds(delay_ms));
    std::mutex mutex;
    std::set<uint64_t> ticks;
    auto sensors =
        ctx.subscriber<SensorSample>("sensors", [&](const SensorSample& s, const SampleInfo&) {
          std::lock_guard<std::mutex> lock(mutex);
          ticks.insert(s.tick());
        });
    ctx.wait_for_stop();
    sensors.reset();
    std::cout << "ticks " << ticks.size() << " first "
              << (ticks.empty() ? -1 : static_cast<long>(*ticks.begin())) << " last "
              << (ticks.empty() ? -1 : static_cast<long>(*ticks.rbegin())) << std::endl;
    return 0;
  });
}
