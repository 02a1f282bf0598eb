#include "deploy/launcher/wiring.h"

#include <algorithm>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>

namespace direx::launch {
namespace {

std::string Describe(const Endpoint& e) {
  return "'" + e.topic + "' (" + e.type + ", " + e.qos +
         (e.exclusive_ownership ? ", exclusive ownership" : "") + ")";
}

std::string Join(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out;
}

}  // namespace

void ParseDescribe(const std::string& text, Placement& placement) {
  try {
    const auto j = nlohmann::json::parse(text);
    placement.component = j.value("component", "");
    placement.drives_time = j.value("drives_time", false);
    for (const auto& t : j.at("topics")) {
      Endpoint e;
      e.topic = t.at("topic");
      e.type = t.at("type");
      e.qos = t.value("qos", "stream");
      e.publishes = t.at("direction") == "publish";
      e.exclusive_ownership = t.value("exclusive_ownership", false);
      e.optional = t.value("optional", false);
      placement.endpoints.push_back(e);
    }
  } catch (const nlohmann::json::exception& e) {
    throw std::runtime_error("bad --describe output: " + std::string(e.what()));
  }
}

std::vector<std::string> CheckWiring(const std::vector<Placement>& placements) {
  std::vector<std::string> errors;
  std::map<std::string, std::vector<std::pair<const Placement*, const Endpoint*>>> writers;
  std::map<std::string, std::pair<const Placement*, const Endpoint*>> first_type;
  for (const Placement& p : placements) {
    for (const Endpoint& e : p.endpoints) {
      auto [it, fresh] = first_type.try_emplace(e.topic, &p, &e);
      if (!fresh && it->second.second->type != e.type) {
        errors.push_back(p.name + " declares " + Describe(e) + " but " + it->second.first->name +
                         " declares it as " + Describe(*it->second.second) +
                         ": one topic carries one type");
      }
      if (e.publishes) writers[e.topic].push_back({&p, &e});
    }
  }
  for (const Placement& p : placements) {
    for (const Endpoint& e : p.endpoints) {
      if (e.publishes) continue;
      const auto w = writers.find(e.topic);
      if (w == writers.end()) {
        if (!e.optional) {
          // The one a bare `direx run` meets: say what drives the robot.
          const std::string hint =
              e.topic == "motors"
                  ? " (nothing drives the robots: set controller.drive_motors: true, or run a "
                    "spec from deploy/experiments/, e.g. sphere_homeokinesis.pbtxt)"
                  : "";
          errors.push_back(p.name + " subscribes to " + Describe(e) +
                           ", which no service of this run publishes" + hint);
        }
        continue;
      }
      // DDS matches a reader and a writer only with the same ownership kind.
      for (const auto& [wp, we] : w->second) {
        if (we->exclusive_ownership != e.exclusive_ownership) {
          errors.push_back(p.name + " subscribes to " + Describe(e) + " but " + wp->name +
                           " publishes " + Describe(*we) + ": the ownership kinds cannot match");
        }
      }
    }
  }
  return errors;
}

std::vector<Expectation> ExpectedMatches(const std::vector<Placement>& placements) {
  std::map<std::string, std::vector<std::string>> publishers, subscribers, optional_readers;
  for (const Placement& p : placements) {
    std::set<std::pair<std::string, bool>> seen;
    for (const Endpoint& e : p.endpoints) {
      if (!seen.insert({e.topic, e.publishes}).second) continue;
      (e.publishes ? publishers : subscribers)[e.topic].push_back(p.name);
      if (!e.publishes && e.optional) optional_readers[e.topic].push_back(p.name);
    }
  }
  std::vector<Expectation> out;
  for (const Placement& p : placements) {
    std::set<std::pair<std::string, bool>> seen;
    for (const Endpoint& e : p.endpoints) {
      if (!seen.insert({e.topic, e.publishes}).second) continue;
      const auto& others = e.publishes ? subscribers : publishers;
      const auto it = others.find(e.topic);
      if (it == others.end()) continue;
      out.push_back({p.name, e.topic, e.publishes, it->second, e.optional,
                     e.publishes ? optional_readers[e.topic] : std::vector<std::string>{}});
    }
  }
  return out;
}

std::vector<std::string> Unmatched(const std::vector<Expectation>& expected,
                                   const std::map<std::string, Health>& health) {
  std::vector<std::string> out;
  for (const Expectation& x : expected) {
    const std::string what =
        x.placement + "'s " + (x.writer ? "writer" : "reader") + " of '" + x.topic + "'";
    const auto h = health.find(x.placement);
    if (h == health.end()) {
      out.push_back(what + ": no heartbeat from " + x.placement + " yet");
      continue;
    }
    bool found = false;
    uint32_t matched = 0;
    for (const EndpointMatch& m : h->second.endpoints()) {
      if (m.topic() != x.topic || m.writer() != x.writer) continue;
      matched = found ? std::min(matched, m.matched()) : m.matched();
      found = true;
    }
    // A peer that chose not to create its optional reader is not waited for.
    size_t required = x.peers.size();
    for (const std::string& peer : x.optional_peers) {
      const auto ph = health.find(peer);
      if (ph == health.end()) continue;
      const auto& eps = ph->second.endpoints();
      if (std::none_of(eps.begin(), eps.end(),
                       [&](const EndpointMatch& m) { return m.topic() == x.topic && !m.writer(); }))
        --required;
    }
    if (!found) {
      if (!x.optional) out.push_back(what + ": " + x.placement + " has not created it");
    } else if (matched < required) {
      out.push_back(what + " has matched " + std::to_string(matched) + " of " +
                    std::to_string(required) + (x.writer ? " readers (" : " writers (") +
                    Join(x.peers) + ")");
    }
  }
  return out;
}

}  // namespace direx::launch
