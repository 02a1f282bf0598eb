// The wiring of a run, checked before anything starts (as Drake's
// DiagramBuilder::Build() rejects bad wiring), and the start barrier's
// expectations: which peers each writer and reader of each placement must
// have matched before the time driver takes its first step.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "direx/idl/health.pb.h"

namespace direx::launch {

// One row of a --describe table.
struct Endpoint {
  std::string topic;
  std::string type;
  std::string qos;  // "stream", "command", "latched", "bulk"
  bool publishes = false;
  bool exclusive_ownership = false;
  bool optional = false;  // a subscription that may have no publisher
};

// One process of the run (or the launcher itself) and its endpoints.
struct Placement {
  std::string name;       // "controller-1"
  std::string component;  // "controller"; empty for a plain service
  bool drives_time = false;
  std::vector<Endpoint> endpoints;
};

// Parses `binary --describe` output into `placement` (component, drives_time,
// endpoints); throws std::runtime_error saying what is wrong.
void ParseDescribe(const std::string& json, Placement& placement);

// Every wiring error, one sentence each naming the placement, topic, type and
// QoS: a non-optional subscription that no placement publishes, a topic with
// two types, a reader and writer whose QoS cannot match (ownership kind).
std::vector<std::string> CheckWiring(const std::vector<Placement>& placements);

// One endpoint's expectation: the peers it must have matched.
struct Expectation {
  std::string placement;
  std::string topic;
  bool writer = false;
  std::vector<std::string> peers;           // placements at the other end
  bool optional = false;                    // an optional subscription the placement may not create
  std::vector<std::string> optional_peers;  // peers whose reader is optional
};
std::vector<Expectation> ExpectedMatches(const std::vector<Placement>& placements);

// The expectations that `health` (last heartbeat per placement name) does
// not meet yet, one sentence each ("recorder's reader of 'motors' has matched
// 0 of 1 writers (controller)"); empty when the barrier is passed.
std::vector<std::string> Unmatched(const std::vector<Expectation>& expected,
                                   const std::map<std::string, Health>& health);

}  // namespace direx::launch
