#include "services/runtime/component.h"

#include <stdexcept>

namespace direx {

int run_component_service(const ComponentKind& kind, int argc, char** argv) {
  Service service(kind.binary, kind.description);
  std::vector<uint32_t> robots;
  service.cli()
      .add_option("--robots", robots,
                  "Robot ids this process serves (default: every robot of the spec)")
      ->delimiter(',');
  bool wait_for_start = false;
  if (kind.drives_time) {
    service.cli().add_flag("--wait-for-start", wait_for_start,
                           "Start paused; take the first step on a SimControl RESUME (the "
                           "launcher sends it when every reader of the run has matched)");
  }
  service.set_component(kind.name, kind.drives_time);
  service.declare_for_spec(kind.topics);
  if (kind.check) service.check_spec(kind.check);
  return service.run(argc, argv, [&](ServiceContext& ctx) {
    ComponentContext context{ctx.bus(),      ctx.spec(), robots,
                             ctx.counters(), ctx.log(),  wait_for_start};
    std::unique_ptr<Component> component = kind.make(context);
    ctx.set_state(Health::READY);
    Counters& counters = ctx.counters();
    component->run([&] { return ctx.stop_requested() || counters.faulted(); });
    if (counters.faulted()) {
      ctx.log().error("stopping on a fault: {}", counters.fault());
      ctx.set_state(Health::STOPPING, "fault: " + counters.fault());
      return 1;
    }
    ctx.set_state(Health::STOPPING, "work done or stop requested");
    return 0;
  });
}

const TopicSpec& topic_in(const std::vector<TopicDecl>& table, const std::string& name) {
  for (const TopicDecl& t : table) {
    if (t.spec.name == name) return t.spec;
  }
  throw std::logic_error("topic '" + name + "' is not in the component's table");
}

}  // namespace direx
