// direx-sim: the robot models as a DDS service (sim_server/runner.h has the
// topics and the lock-step / free-running semantics).
#include <cstdint>
#include <vector>

#include "services/runtime/service.h"
#include "sim_server/runner.h"
#include "sim_server/world.h"

int main(int argc, char** argv) {
  using namespace direx;
  Service service("direx-sim",
                  "Simbody robots (sphere with three masses, hexapod): sensors out, motors in, "
                  "lock-step or free-running (specs/simbody.md).");
  std::vector<uint32_t> robots;
  service.cli()
      .add_option("--robots", robots,
                  "Robot ids this process serves (default: every robot of the spec)")
      ->delimiter(',');
  for (const TopicDecl& topic : sim::simTopics()) service.declare(topic);
  // Configuration errors surface before anything starts, naming the field.
  service.check_spec([](const ExperimentSpec& spec) {
    for (const RobotSpec& r : spec.robots())
      sim::resolveParams(spec.sim(),
                         r.kind() == HEXAPOD ? sim::RobotKind::kHexapod : sim::RobotKind::kSphere);
  });
  return service.run(argc, argv, [&](ServiceContext& ctx) {
    sim::SimRunner runner(ctx.bus(), ctx.spec(), robots, sim::optionsFromSpec(ctx.spec()),
                          ctx.counters());
    ctx.set_state(Health::READY);
    ctx.log().info("serving {} robot(s), {} mode", ctx.spec().robots_size(),
                   ctx.spec().time_mode() == LOCK_STEP ? "lock-step" : "free-running");
    runner.run([&] { return ctx.stop_requested(); });
    ctx.set_state(Health::STOPPING, "duration reached or stop requested");
    return 0;
  });
}
