// The --describe JSON every direx binary prints: its name, version and topic
// table. Header-only, so that tools without DDS (the offline experiment CLIs)
// print the same format with an empty table.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#ifndef DIREX_VERSION
#define DIREX_VERSION "0.0.0"
#endif

namespace direx {

// `topics`: an array of {topic, type, direction, qos, keyed, exclusive_ownership, rate_hz,
// optional, description}; `extra`: more top-level fields (component, drives_time).
inline std::string describe_json(const std::string& service,
                                 const nlohmann::json& topics = nlohmann::json::array(),
                                 const nlohmann::json& extra = nlohmann::json::object()) {
  nlohmann::json out{{"service", service}, {"version", DIREX_VERSION}, {"topics", topics}};
  out.update(extra);
  return out.dump(2);
}

}  // namespace direx
