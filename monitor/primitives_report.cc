#include "monitor/primitives_report.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "direx/idl/model.pb.h"
#include "monitor/descriptors.h"
#include "monitor/plot_text.h"
#include "monitor/run_summary.h"
#include "services/runtime/spec.h"

namespace direx::monitor {
namespace fs = std::filesystem;
namespace {

double Get(const Primitive& p, const char* key) {
  const auto it = p.behaviour().find(key);
  return it == p.behaviour().end() ? std::nan("") : it->second;
}

Descriptor Target(const Primitive& p) {
  Descriptor d;
  d.speed = Get(p, "speed");
  d.axis = {Get(p, "axis_x"), Get(p, "axis_y"), Get(p, "axis_z")};
  d.coherence = Get(p, "coherence");
  d.motor_freq_hz = Get(p, "motor_freq_hz");
  return d;
}

std::string Fmt(double v, int precision = 2) {
  if (!std::isfinite(v)) return "–";
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(precision);
  s << v;
  return s.str();
}

std::string Axis(const Descriptor& d) {
  return "(" + Fmt(d.axis[0]) + ", " + Fmt(d.axis[1]) + ", " + Fmt(d.axis[2]) + ")";
}

nlohmann::json DescriptorJson(const Descriptor& d) {
  auto num = [](double v) {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  };
  return {{"speed", num(d.speed)},
          {"axis", {num(d.axis[0]), num(d.axis[1]), num(d.axis[2])}},
          {"coherence", num(d.coherence)},
          {"motor_freq_hz", num(d.motor_freq_hz)},
          {"steps", d.steps}};
}

}  // namespace

nlohmann::json summarize_primitives(const std::string& run_dir_arg,
                                    const PrimitivesReportOptions& options) {
  const fs::path run_dir(run_dir_arg);
  const ExperimentSpec spec = load_spec((run_dir / "spec.pbtxt").string(), {});
  const double dt = spec.sim().control_dt() > 0 ? spec.sim().control_dt() : 0.01;
  const double L = spec.sim().sphere().diameter() > 0 ? spec.sim().sphere().diameter() : 1.0;
  const double play_s = spec.player().tour_play_s() > 0 ? spec.player().tour_play_s() : 60.0;
  const double settle_s = std::min(options.settle_s, play_s / 6);
  nlohmann::json out = nlohmann::json::object();
  RunObserver observer;
  bool observed = false;
  std::ostringstream md;
  for (const RobotSpec& robot : spec.robots()) {
    const fs::path model_path = run_dir / ("model_" + std::to_string(robot.id()) + ".pb");
    if (!fs::exists(model_path)) continue;
    Model model;
    {
      std::ifstream in(model_path, std::ios::binary);
      if (!in || !model.ParseFromIstream(&in)) {
        throw std::runtime_error("cannot read model " + model_path.string());
      }
    }
    if (!observed) {
      observe_recording_set(run_dir.string(), observer);
      observed = true;
    }
    const bool sphere = robot.kind() == SPHERE;
    const std::vector<uint64_t> episodes = observer.episodes(robot.id());
    nlohmann::json r;
    r["primitives"] = nlohmann::json::array();
    const int K = model.primitives_size();
    // Homeokinesis in the exploration episode.
    Descriptor explore;
    if (!episodes.empty() && sphere) {
      const Trajectory tr = observer.trajectories(dt, episodes[0])[robot.id()];
      explore = DescribeSphereRange(tr, 0, static_cast<int>(tr.steps()), L);
      r["homeokinesis"] = DescriptorJson(explore);
    }
    md << "\n## Primitives, robot " << robot.id() << "\n\n"
       << K << " primitives from the exploration episode (model_" << robot.id()
       << ".pb). Each was played closed loop "
       << "in its own episode from rest; its descriptor is over the episode after "
       << Fmt(settle_s, 1) << " s. Reproduces = speed within 15 % and rolling axis "
       << "within 20° of the behaviour's.\n\n"
       << "| primitive | share | found at (s) | NRMSE | behaviour: speed (L/s) | axis | coherence "
          "| replay: speed (L/s) | axis | coherence | axis error (°) | reproduces |\n"
       << "|---:|---:|---:|---:|---:|---|---:|---:|---|---:|---:|:---:|\n";
    int reproduced = 0, replayed = 0;
    double best_speed = 0;
    std::ofstream dat(run_dir / "plots" / ("primitives_r" + std::to_string(robot.id()) + ".dat"));
    for (int k = 0; k < K; ++k) {
      const Primitive& p = model.primitives(k);
      const Descriptor target = Target(p);
      nlohmann::json pj = {{"index", k},
                           {"share", Get(p, "share")},
                           {"found_at_s", Get(p, "found_at_s")},
                           {"nrmse", p.nrmse()},
                           {"behaviour", DescriptorJson(target)}};
      Descriptor replay;
      bool have_replay = false;
      if (static_cast<std::size_t>(k + 1) < episodes.size() && sphere) {
        const Trajectory tr =
            observer.trajectories(dt, episodes[static_cast<std::size_t>(k + 1)])[robot.id()];
        const int begin = static_cast<int>(std::lround(settle_s / dt));
        if (static_cast<int>(tr.steps()) > begin + 1) {
          replay = DescribeSphereRange(tr, begin, static_cast<int>(tr.steps()), L);
          have_replay = true;
          ++replayed;
          const bool ok = Reproduces(replay, target);
          reproduced += ok;
          best_speed = std::max(best_speed, replay.speed);
          pj["replay"] = DescriptorJson(replay);
          pj["axis_error_deg"] = AxisAngleDeg(replay, target);
          pj["speed_error"] = target.speed > 0 ? replay.speed / target.speed - 1 : std::nan("");
          pj["reproduces"] = ok;
          pj["episode"] = episodes[static_cast<std::size_t>(k + 1)];
          // Every 10th step (10 Hz at 100 Hz is a smooth path) and the last: fewer points
          // to draw.
          for (std::size_t s = 0; s < tr.steps(); ++s) {
            if (s % 10 == 0 || s + 1 == tr.steps()) dat << tr.px[s] << ' ' << tr.py[s] << '\n';
          }
          dat << "\n\n";
        }
      }
      r["primitives"].push_back(pj);
      md << "| " << k << " | " << Fmt(Get(p, "share")) << " | " << Fmt(Get(p, "found_at_s"), 1)
         << " | " << Fmt(p.nrmse(), 3) << " | " << Fmt(target.speed) << " | " << Axis(target)
         << " | " << Fmt(target.coherence) << " | "
         << (have_replay
                 ? Fmt(replay.speed) + " | " + Axis(replay) + " | " + Fmt(replay.coherence) +
                       " | " + Fmt(AxisAngleDeg(replay, target), 0) + " | " +
                       (Reproduces(replay, target) ? "yes" : "no")
                 : std::string("not played | | | |"))
         << " |\n";
    }
    std::vector<Descriptor> targets;
    for (int k = 0; k < K; ++k) targets.push_back(Target(model.primitives(k)));
    r["distinct_behaviours"] = sphere ? CountDistinct(targets) : K;
    r["distinct_rolls"] = sphere ? CountDistinctRolls(targets) : K;
    r["replayed"] = replayed;
    r["reproduced"] = reproduced;
    r["best_replay_speed"] = best_speed;
    if (sphere && !episodes.empty()) {
      r["best_at_least_homeokinesis"] = best_speed >= explore.speed;
      md << "\nReproduced " << reproduced << " of " << replayed << " played; best replay speed "
         << Fmt(best_speed) << " L/s against homeokinesis' " << Fmt(explore.speed)
         << " L/s over its exploration.\n";
    }
    if (sphere) {
      md << "Distinct behaviours: " << r["distinct_rolls"].get<int>()
         << " that are one roll (coherence >= " << kRollCoherence << ", >= " << kRollSpeed
         << " L/s); " << r["distinct_behaviours"].get<int>() << " counting mixtures.\n";
    }
    dat.close();
    if (replayed > 0) {
      const std::string name = "primitives_r" + std::to_string(robot.id());
      std::ofstream gp(run_dir / "plots" / (name + ".gp"));
      gp << "set terminal pngcairo size 800,800 noenhanced font 'Sans,10'\n"
         << "set output 'plots/" << name << ".png'\n"
         << "set title 'Primitives played from rest, robot " << robot.id() << " (xy, m)'\n"
         << "set size ratio -1\nset grid\nset key outside right top\n"
         << "plot for [k=0:" << replayed - 1 << "] 'plots/" << name
         << ".dat' index k with lines title sprintf('primitive %d', k)\n";
      gp.close();
      const std::string command = "cd " + Quote(run_dir.string()) + " && " + options.gnuplot +
                                  " plots/" + name + ".gp > plots/" + name + ".log 2>&1";
      if (std::system(command.c_str()) == 0) {
        md << "\n![Primitives, robot " << robot.id() << "](plots/" << name << ".png)\n";
      }
    }
    out[std::to_string(robot.id())] = r;
  }
  if (out.empty()) return out;
  std::ofstream js(run_dir / "primitives.json");
  js << out.dump(2) << "\n";
  std::ofstream report(run_dir / "report.md", std::ios::app);
  report << md.str();
  return out;
}

}  // namespace direx::monitor
