// direx-node: several components in one process on the in-memory bus
// (services/runtime/component.h), the placement behind `direx run
// --in-process`. The components are the ones the distributed run starts as
// processes, built from the same spec in the same order, so a seed gives the
// same messages in either placement; only the node's own health and schema go
// over DDS, with each component's counters prefixed by its placement name.
//
//   direx-node --spec RUN/spec.pbtxt --component recorder --component controller --component sim
//   direx-node --component controller=controller-0:0,2 ...   (name and robots of a placement)
#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <sstream>
#include <thread>
#include <vector>

#include "monitor/recorder.h"
#include "services/controller/controller_component.h"
#include "services/player/player_component.h"
#include "services/runtime/component.h"
#include "services/runtime/memory_bus.h"
#include "services/runtime/service.h"
#include "services/trainer/trainer_component.h"
#include "sim_server/runner.h"

namespace direx {
namespace {

const std::vector<const ComponentKind*>& Kinds() {
  static const std::vector<const ComponentKind*> kinds = {
      &monitor::RecorderKind(), &controller::ControllerKind(), &trainer::TrainerKind(),
      &player::PlayerKind(), &sim::SimKind()};
  return kinds;
}

struct Slot {
  const ComponentKind* kind = nullptr;
  std::string name;
  std::vector<uint32_t> robots;
};

// "kind[=name][:r,r,...]"; throws std::invalid_argument naming the argument.
Slot ParseSlot(const std::string& arg) {
  Slot slot;
  std::string head = arg, robots;
  if (const auto colon = arg.find(':'); colon != std::string::npos) {
    head = arg.substr(0, colon);
    robots = arg.substr(colon + 1);
  }
  std::string kind = head;
  if (const auto eq = head.find('='); eq != std::string::npos) {
    kind = head.substr(0, eq);
    slot.name = head.substr(eq + 1);
  }
  for (const ComponentKind* k : Kinds()) {
    if (k->name == kind) slot.kind = k;
  }
  if (slot.kind == nullptr) {
    std::string known;
    for (const ComponentKind* k : Kinds()) known += (known.empty() ? "" : ", ") + k->name;
    throw std::invalid_argument("--component " + arg + ": unknown component '" + kind +
                                "' (known: " + known + ")");
  }
  if (slot.name.empty()) slot.name = slot.kind->name;
  std::stringstream list(robots);
  for (std::string item; std::getline(list, item, ',');) {
    try {
      slot.robots.push_back(static_cast<uint32_t>(std::stoul(item)));
    } catch (const std::exception&) {
      throw std::invalid_argument("--component " + arg + ": bad robot id '" + item + "'");
    }
  }
  return slot;
}

}  // namespace
}  // namespace direx

int main(int argc, char** argv) {
  using namespace direx;
  Service service("direx-node",
                  "Runs several components in one process on the in-memory bus (the placement of "
                  "`direx run --in-process`).");
  std::vector<std::string> args;
  service.cli().add_option("--component", args,
                           "A component to run, kind[=name][:robots], in start order (repeatable); "
                           "kinds: recorder, controller, sim");
  std::vector<Slot> slots;
  service.check_spec([&](const ExperimentSpec& spec) {
    slots.clear();
    for (const std::string& a : args) slots.push_back(ParseSlot(a));
    for (const Slot& s : slots) {
      if (s.kind->check) s.kind->check(spec);
    }
  });
  return service.run(argc, argv, [&](ServiceContext& ctx) {
    if (slots.empty()) {
      ctx.log().error("no --component given: nothing to run");
      return 2;
    }
    std::unique_ptr<Bus> bus = make_memory_bus();
    std::vector<std::unique_ptr<Counters>> counters;
    std::vector<std::unique_ptr<Component>> components;
    for (const Slot& s : slots) {
      counters.push_back(std::make_unique<Counters>());
      ComponentContext c{*bus, ctx.spec(), s.robots, *counters.back(), ctx.log()};
      components.push_back(s.kind->make(c));
    }
    // Each component's counters in the node's heartbeat, as "<name>.<counter>".
    auto publish_counters = [&] {
      for (std::size_t i = 0; i < slots.size(); ++i) {
        for (const auto& [key, value] : counters[i]->snapshot())
          ctx.counters()[slots[i].name + "." + key] = value;
      }
    };
    ctx.set_state(Health::READY);
    // Time drivers run on this thread; the rest until the drivers are done.
    std::atomic<bool> done{false};
    // A component's fault (an exception on its thread or out of a callback)
    // stops the whole node: its components share one run.
    auto faulted = [&] {
      for (const auto& c : counters)
        if (c->faulted()) return true;
      return false;
    };
    // The other components stop one at a time, in reverse start order, once the drivers
    // are done: what one publishes as it stops (the trainer's model and metrics at the
    // end of the stream) still reaches those started before it (the recorder).
    std::vector<std::unique_ptr<std::atomic<bool>>> stopping;
    std::vector<std::thread> threads(slots.size());
    for (std::size_t i = 0; i < slots.size(); ++i) {
      stopping.push_back(std::make_unique<std::atomic<bool>>(false));
      if (slots[i].kind->drives_time) continue;
      threads[i] = std::thread([&, i] {
        try {
          components[i]->run([&, i] { return stopping[i]->load() || faulted(); });
        } catch (const std::exception& e) {
          counters[i]->report_fault(e.what());
        }
      });
    }
    std::thread reporter([&] {
      while (!done && !ctx.wait_for_stop(std::chrono::milliseconds(100))) publish_counters();
    });
    bool drivers = false;
    for (std::size_t i = 0; i < slots.size(); ++i) {
      if (!slots[i].kind->drives_time) continue;
      drivers = true;
      try {
        components[i]->run([&] { return ctx.stop_requested() || faulted(); });
      } catch (const std::exception& e) {
        counters[i]->report_fault(e.what());
      }
    }
    if (!drivers) {
      while (!ctx.wait_for_stop(std::chrono::milliseconds(20)) && !faulted()) {
      }
    }
    done = true;
    for (std::size_t i = slots.size(); i-- > 0;) {
      stopping[i]->store(true);
      if (threads[i].joinable()) threads[i].join();
    }
    reporter.join();
    publish_counters();
    ctx.set_state(Health::STOPPING, "time drivers done or stop requested");
    // Destroyed in reverse start order: the time driver first, the recorder last.
    while (!components.empty()) components.pop_back();
    for (std::size_t i = 0; i < slots.size(); ++i) {
      if (counters[i]->faulted()) {
        ctx.log().error("{}: stopping on a fault: {}", slots[i].name, counters[i]->fault());
        return 1;
      }
    }
    return 0;
  });
}
