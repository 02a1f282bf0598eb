// A component is one part of a run (the sim, a controller, the recorder) as a
// class over a Bus: built from the resolved spec and the robots it serves, its
// topics declared once in its kind's table, seeded only through derive_seed
// (services/runtime/seed.h). The same component runs in its own process over
// DDS (run_component_service, a binary's whole main) or beside the others in
// one process on the in-memory bus (direx-node, `direx run --in-process`), so
// an in-process run is the distributed run, message for message
// (docs/design.md).
//
//   const ComponentKind& kind = sim::SimKind();
//   int main(int argc, char** argv) { return run_component_service(kind, argc, argv); }
#pragma once

#include <spdlog/logger.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "direx/idl/experiment.pb.h"
#include "services/runtime/bus.h"
#include "services/runtime/counters.h"
#include "services/runtime/service.h"

namespace direx {

// What a component is built from.
struct ComponentContext {
  Bus& bus;
  const ExperimentSpec& spec;
  std::vector<uint32_t> robots;  // the robots it serves; empty = every robot of the spec
  Counters& counters;            // published in the health heartbeat
  spdlog::logger& log;
  // Time drivers (the sim): start paused, and take the first step when a
  // SimControl RESUME arrives: the launcher's start barrier sends it once every
  // reader of the run has matched its writers.
  bool wait_for_start = false;
};

class Component {
 public:
  virtual ~Component() = default;
  // Works until `stop()` returns true, or until its own work is done (the sim
  // at the spec's end time).
  virtual void run(const std::function<bool()>& stop) = 0;
};

// One kind of component: how to describe, check and build it.
struct ComponentKind {
  std::string name;         // "sim": a placement name and the in-process counter prefix
  std::string binary;       // "direx-sim": the service that runs it alone
  std::string description;  // --help
  // Its topic table for a spec: exactly the writers and readers it creates.
  std::function<std::vector<TopicDecl>(const ExperimentSpec&)> topics;
  // Validates its part of the spec; throws std::invalid_argument naming the field.
  std::function<void(const ExperimentSpec&)> check;
  std::function<std::unique_ptr<Component>(ComponentContext&)> make;
  bool drives_time = false;
};

// A service binary's main for one component: the Service conventions
// (services/runtime/service.h) plus --robots, and --wait-for-start for time
// drivers; READY once the component is built.
int run_component_service(const ComponentKind& kind, int argc, char** argv);

// The table entry of `name`; throws std::logic_error if the table lacks it
// (a component uses only topics it declares).
const TopicSpec& topic_in(const std::vector<TopicDecl>& table, const std::string& name);

}  // namespace direx
