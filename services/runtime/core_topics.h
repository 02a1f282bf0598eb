// The core topics of a direx run (DESIGN.md "Messages and topics"): names,
// message types and QoS in one table, for tools that follow a whole run (the
// recorder subscribes to these at start, before their writers appear).
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

#include "direx/idl/controller.pb.h"
#include "direx/idl/episode.pb.h"
#include "direx/idl/health.pb.h"
#include "direx/idl/metric.pb.h"
#include "direx/idl/model.pb.h"
#include "direx/idl/motor.pb.h"
#include "direx/idl/options.pb.h"
#include "direx/idl/parameter.pb.h"
#include "direx/idl/pose.pb.h"
#include "direx/idl/schema.pb.h"
#include "direx/idl/sensor.pb.h"
#include "direx/idl/sim_control.pb.h"
#include "services/runtime/bus.h"

namespace direx {

inline std::vector<TopicSpec> core_topics() {
  return {topic_of<SensorSample>("sensors", Qos::kStream),
          topic_of<MotorCommand>("motors", Qos::kCommand, /*exclusive_ownership=*/true),
          topic_of<MotorCommand>("exploration", Qos::kCommand),
          topic_of<ControllerState>("controller_state", Qos::kStream),
          topic_of<Model>("models", Qos::kBulk),
          topic_of<Metric>("metrics", Qos::kStream),
          topic_of<OptionChoice>("options", Qos::kCommand),
          topic_of<SimControl>("sim_control", Qos::kCommand),
          topic_of<Episode>("episodes", Qos::kLatched),
          topic_of<PoseFrame>("poses", Qos::kStream),
          topic_of<ParameterRequest>("parameters", Qos::kCommand),
          topic_of<ParameterReply>("parameter_replies", Qos::kStream),
          topic_of<Health>("health", Qos::kStream),
          topic_of<SchemaAnnouncement>("schema", Qos::kLatched)};
}

// The core topic of that name; throws std::logic_error if there is none.
inline TopicSpec core_topic(const std::string& name) {
  for (TopicSpec& t : core_topics()) {
    if (t.name == name) return t;
  }
  throw std::logic_error("no core topic '" + name + "'");
}

}  // namespace direx
