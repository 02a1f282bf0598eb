// The core topics of a direx run (DESIGN.md "Messages and topics"): names,
// message types and QoS in one table, for tools that follow a whole run (the
// recorder and the live view bridge subscribe to these at start, before their
// writers appear: observed_core_topics()).
#pragma once

#include <algorithm>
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
          topic_of<MotorCommand>("exploration", Qos::kStream),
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

// How a tool that follows a whole run (the recorder, the live view bridge)
// reads a topic: a deep reliable transient-local reader matches every direx
// profile and keeps up with bursts; only the ownership kind must equal the
// writer's, and the key the type's.
inline TopicSpec observed(TopicSpec topic) {
  topic.qos = Qos::kStream;
  return topic;
}

// The core topics such a tool subscribes to at once, in table order: those
// named in `wanted`, or every one when it is empty.
inline std::vector<TopicSpec> observed_core_topics(const std::vector<std::string>& wanted = {}) {
  std::vector<TopicSpec> out;
  for (const TopicSpec& t : core_topics()) {
    if (wanted.empty() || std::find(wanted.begin(), wanted.end(), t.name) != wanted.end())
      out.push_back(observed(t));
  }
  return out;
}

// The topic of a discovered writer, as such a tool reads it.
inline TopicSpec observed_topic(const DiscoveredEndpoint& writer) {
  TopicSpec spec;
  spec.name = writer.topic;
  spec.type = writer.type;
  spec.keyed = writer.keyed;
  spec.exclusive_ownership = writer.exclusive_ownership;
  return observed(spec);
}

}  // namespace direx
