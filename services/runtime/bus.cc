#include "services/runtime/bus.h"

#include <chrono>
#include <stdexcept>
#include <string>

namespace direx {

std::string_view to_string(Qos qos) {
  switch (qos) {
    case Qos::kStream:
      return "stream";
    case Qos::kCommand:
      return "command";
    case Qos::kLatched:
      return "latched";
    case Qos::kBulk:
      return "bulk";
  }
  return "?";
}

Qos qos_from_string(std::string_view name) {
  for (Qos q : {Qos::kStream, Qos::kCommand, Qos::kLatched, Qos::kBulk}) {
    if (to_string(q) == name) return q;
  }
  throw std::invalid_argument("unknown QoS profile '" + std::string(name) +
                              "' (stream, command, latched, bulk)");
}

int64_t wall_time_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace direx
