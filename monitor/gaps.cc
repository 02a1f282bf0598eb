#include "monitor/gaps.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "monitor/mcap_reader.h"
#include "monitor/segments.h"

namespace direx::monitor {

GapFinder::GapFinder(double control_dt, uint32_t pose_decimation)
    : dt_(control_dt), pose_stride_(pose_decimation > 0 ? pose_decimation : 4) {}

void GapFinder::on_sensors(const SensorSample& s) {
  Steps& steps = sensors_[s.robot_id()];
  steps.recorded.push_back(s.step());
  // The sample reports the step before it; an episode's first sample has no command.
  if (s.command_source().empty() && s.tick() > 0 && s.step() > 0)
    steps.held.push_back(s.step() - 1);
}

void GapFinder::on_poses(const PoseFrame& p) { poses_[p.robot_id()].recorded.push_back(p.step()); }

namespace {

std::vector<uint64_t> Sorted(std::vector<uint64_t> v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  return v;
}

// Runs of missing multiples of `stride` in [0, end) between the recorded steps.
void Missing(const std::string& topic, uint32_t robot, const std::vector<uint64_t>& recorded,
             uint64_t stride, uint64_t end, std::vector<StepGap>* out) {
  uint64_t expected = 0;  // the next step that should be there
  auto gap = [&](uint64_t from, uint64_t to_exclusive) {
    if (to_exclusive <= from) return;
    const uint64_t last = to_exclusive - 1 - (to_exclusive - 1 - from) % stride;
    out->push_back({topic, robot, from, last, (last - from) / stride + 1});
  };
  for (const uint64_t step : recorded) {
    if (step % stride != 0) continue;  // not one of this topic's steps
    gap(expected, step);
    expected = step + stride;
  }
  // The sim's last step published is end - 1.
  if (end > 0) gap(expected, end);
}

}  // namespace

std::vector<StepGap> GapFinder::recording_gaps(uint64_t sim_steps) const {
  std::vector<StepGap> out;
  for (const auto& [robot, steps] : sensors_)
    Missing("sensors", robot, Sorted(steps.recorded), 1, sim_steps, &out);
  for (const auto& [robot, steps] : poses_)
    Missing("poses", robot, Sorted(steps.recorded), pose_stride_, sim_steps, &out);
  return out;
}

std::vector<StepGap> GapFinder::held_runs() const {
  std::vector<StepGap> out;
  for (const auto& [robot, steps] : sensors_) {
    const std::vector<uint64_t> held = Sorted(steps.held);
    for (size_t i = 0; i < held.size();) {
      size_t j = i;
      while (j + 1 < held.size() && held[j + 1] == held[j] + 1) ++j;
      if (j - i + 1 >= kMinHeldRun) out.push_back({"motors", robot, held[i], held[j], j - i + 1});
      i = j + 1;
    }
  }
  return out;
}

nlohmann::json GapFinder::Report(uint64_t sim_steps, int segments) const {
  auto entry = [&](const StepGap& g) {
    return nlohmann::json{{"topic", g.topic},
                          {"robot", g.robot},
                          {"from_step", g.from_step},
                          {"to_step", g.to_step},
                          {"samples", g.samples},
                          {"from_t", static_cast<double>(g.from_step) * dt_},
                          {"to_t", static_cast<double>(g.to_step) * dt_}};
  };
  nlohmann::json gaps = nlohmann::json::array(), held = nlohmann::json::array();
  for (const StepGap& g : recording_gaps(sim_steps)) gaps.push_back(entry(g));
  for (const StepGap& g : held_runs()) held.push_back(entry(g));
  nlohmann::json held_steps = nlohmann::json::object();
  for (const auto& [robot, steps] : sensors_)
    held_steps[std::to_string(robot)] = Sorted(steps.held).size();
  return {{"segments", segments}, {"sim_steps", sim_steps},   {"gaps", gaps},
          {"held", held},         {"held_steps", held_steps}, {"held_min_run", kMinHeldRun}};
}

nlohmann::json find_gaps(const std::string& run_dir, double control_dt, uint32_t pose_decimation) {
  GapFinder finder(control_dt, pose_decimation);
  const std::vector<std::string> segments = recording_segments(run_dir);
  SensorSample sensors;
  PoseFrame poses;
  for (const std::string& path : segments) {
    mcap::Reader reader(path);
    reader.Scan(
        [&](const mcap::Channel& channel, const mcap::Schema*, const mcap::MessageView& message) {
          const auto size = static_cast<int>(message.data.size());
          if (channel.topic == "sensors" && sensors.ParseFromArray(message.data.data(), size)) {
            finder.on_sensors(sensors);
          } else if (channel.topic == "poses" && poses.ParseFromArray(message.data.data(), size)) {
            finder.on_poses(poses);
          }
        });
  }
  // The launcher's count of the sim's steps, when the run had one.
  uint64_t sim_steps = 0;
  std::ifstream services(std::filesystem::path(run_dir) / "services.json");
  if (services) {
    try {
      sim_steps = nlohmann::json::parse(services).value("sim_steps", uint64_t{0});
    } catch (const nlohmann::json::exception&) {
      sim_steps = 0;  // an unreadable services.json: the tail is not checked
    }
  }
  return finder.Report(sim_steps, static_cast<int>(segments.size()));
}

}  // namespace direx::monitor
