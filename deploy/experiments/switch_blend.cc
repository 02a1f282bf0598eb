// switch_blend: the switch and blend tests of issue 13 on a trained run
// (docs/RESULTS.md "Switch and blend (issue 13)", docs/primitives.md).
//
//   switch_blend RUN_DIR [--morph-s 1] [--out FILE]
//
// It reads RUN_DIR/spec.pbtxt and RUN_DIR/model_0.pb (the trainer's network) and plays the
// primitives closed loop on the run's own sphere (sim_server/world.h, the same World the
// sim service steps; sensors x_t in, y_t out, as direx-player does) through the player's
// algorithm (learner/primitives.h PrimitivePlayer), with options scheduled at exact ticks:
//
//   replay  primitive k from rest for tour_play_s (60 s), described after 10 s: the tour's
//           own episode (same reset seed, same steps), so it checks the harness against the
//           run's primitives.json; and the time from rest until the window rule below
//           first holds (the control for a switch's reach time);
//   switch  for every ordered pair (a, b): a from rest for --before-s (30 s), then
//           Select(b, morph) and --after-s (30 s) more. Every 0.1 s the descriptor of the
//           last --window-s (1 s) is compared with b's behaviour (the trainer's descriptor)
//           and with b's replay, by the replay test (speed within 15 %, axis within 20°):
//           reached = the first window end t after the switch from which every window end
//           in [t, t + --stay-s (3 s)] matches; the reach time is t minus the switch tick;
//   blend   for every pair (a < b) and mu in {0, .25, .5, .75, 1}: Blend((1-mu) e_a + mu e_b)
//           from rest for tour_play_s, described after 10 s.
//
// Writes one JSON object (stdout, or --out): every descriptor, reach times and the windows'
// errors. Whether a blend is monotonic is decided by deploy/experiments/switch_blend.py.
// Deterministic: the sphere starts fixed, without sensor noise, as in the spec.
#include <google/protobuf/text_format.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "direx/idl/experiment.pb.h"
#include "learner/model_io.h"
#include "learner/primitives.h"
#include "monitor/behaviour.h"
#include "monitor/descriptors.h"
#include "services/runtime/seed.h"
#include "sim_server/world.h"

namespace {

using direx::monitor::Descriptor;
using direx::monitor::Trajectory;
using nlohmann::json;

struct Options {
  std::string run_dir;
  std::string out;
  double morph_s = 1.0;
  double before_s = 30.0;
  double after_s = 30.0;
  double window_s = 1.0;
  double stay_s = 3.0;
  double settle_s = 10.0;
  double check_every_s = 0.1;
};

[[noreturn]] void Usage(const std::string& why) {
  std::cerr << "switch_blend: " << why << "\n"
            << "usage: switch_blend RUN_DIR [--morph-s S] [--before-s S] [--after-s S]\n"
               "       [--window-s S] [--stay-s S] [--out FILE]\n";
  std::exit(2);
}

Options Parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto number = [&](double& target) {
      if (i + 1 >= argc) Usage(a + " needs a value");
      char* end = nullptr;
      target = std::strtod(argv[++i], &end);
      if (end == argv[i] || *end != '\0' || !std::isfinite(target) || target < 0) {
        Usage(a + ": '" + argv[i] + "' is not a number >= 0");
      }
    };
    if (a == "--morph-s") {
      number(o.morph_s);
    } else if (a == "--before-s") {
      number(o.before_s);
    } else if (a == "--after-s") {
      number(o.after_s);
    } else if (a == "--window-s") {
      number(o.window_s);
    } else if (a == "--stay-s") {
      number(o.stay_s);
    } else if (a == "--out") {
      if (i + 1 >= argc) Usage("--out needs a file");
      o.out = argv[++i];
    } else if (!a.empty() && a[0] == '-') {
      Usage("unknown option " + a);
    } else if (o.run_dir.empty()) {
      o.run_dir = a;
    } else {
      Usage("one run folder only");
    }
  }
  if (o.run_dir.empty()) Usage("no run folder");
  if (o.window_s <= 0) Usage("--window-s must be > 0");
  return o;
}

json DescriptorJson(const Descriptor& d) {
  auto num = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
  return {{"speed", num(d.speed)},
          {"axis", {num(d.axis[0]), num(d.axis[1]), num(d.axis[2])}},
          {"coherence", num(d.coherence)},
          {"motor_freq_hz", num(d.motor_freq_hz)}};
}

double Get(const direx::Primitive& p, const char* key) {
  const auto it = p.behaviour().find(key);
  return it == p.behaviour().end() ? std::nan("") : it->second;
}

Descriptor Target(const direx::Primitive& p) {
  Descriptor d;
  d.speed = Get(p, "speed");
  d.axis = {Get(p, "axis_x"), Get(p, "axis_y"), Get(p, "axis_z")};
  d.coherence = Get(p, "coherence");
  d.motor_freq_hz = Get(p, "motor_freq_hz");
  return d;
}

// One episode of the sphere under the player, recorded as the monitor records a run.
class Episode {
 public:
  Episode(direx::sim::World& world, direx::learner::PrimitivePlayer& player, uint64_t seed,
          double dt)
      : world_(world), player_(player), dt_(dt) {
    world_.reset(seed);
    player_.ResetState();
    tr_.num_sensors = world_.numSensors();
    tr_.num_motors = world_.numMotors();
    tr_.control_dt = dt;
    x_.resize(world_.numSensors());
    y_ = Eigen::VectorXd::Zero(world_.numMotors());
  }
  // Plays `steps` steps: x_t recorded, y_t = Step(x_t), the world steps.
  void Play(int steps) {
    for (int s = 0; s < steps; ++s) {
      const std::vector<double>& x = world_.sensors();
      for (int i = 0; i < x_.size(); ++i) x_[i] = x[static_cast<std::size_t>(i)];
      const direx::sim::TaskSignals& task = world_.task();
      player_.Step(x_, y_);
      tr_.t.push_back(world_.time());
      tr_.sensors.insert(tr_.sensors.end(), x.begin(), x.end());
      tr_.clean.insert(tr_.clean.end(), x.begin(), x.end());
      for (int i = 0; i < y_.size(); ++i) tr_.motors.push_back(y_[i]);
      tr_.px.push_back(task.position.x);
      tr_.py.push_back(task.position.y);
      tr_.pz.push_back(task.position.z);
      tr_.vx.push_back(task.velocity.x);
      tr_.vy.push_back(task.velocity.y);
      tr_.speed.push_back(std::hypot(task.velocity.x, task.velocity.y));
      tr_.up_z.push_back(task.up.z);
      tr_.tle.push_back(0);
      tr_.xi_sq.push_back(0);
      tr_.tle_mean.push_back(0);
      tr_.xi_sq_mean.push_back(0);
      if (!world_.step(y_.data(), static_cast<std::size_t>(y_.size()))) ++tr_.divergences;
    }
  }
  int steps() const { return static_cast<int>(tr_.steps()); }
  const Trajectory& trajectory() const { return tr_; }

 private:
  direx::sim::World& world_;
  direx::learner::PrimitivePlayer& player_;
  double dt_;
  Trajectory tr_;
  Eigen::VectorXd x_, y_;
};

// The first window end (steps after `from`) from which the window descriptor of the last
// `window` steps matches `target` at every check (each `every` steps) for `stay` steps;
// null if never within [from, until].
json ReachTime(const Trajectory& tr, int from, int until, int window, int stay, int every,
               const Descriptor& target, double body_length_m, double dt) {
  std::vector<int> ends;
  std::vector<char> match;
  for (int end = std::max(from, window); end <= until; end += every) {
    ends.push_back(end);
    match.push_back(direx::monitor::Reproduces(
        direx::monitor::DescribeSphereRange(tr, end - window, end, body_length_m), target));
  }
  const std::size_t checks = static_cast<std::size_t>(stay / every);
  for (std::size_t i = 0; i + checks < match.size(); ++i) {
    bool all = true;
    for (std::size_t j = 0; j <= checks && all; ++j) all = match[i + j];
    if (all) return (ends[i] - from) * dt;
  }
  return nullptr;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = Parse(argc, argv);
  try {
    direx::ExperimentSpec spec;
    {
      std::ifstream in(o.run_dir + "/spec.pbtxt");
      if (!in) throw std::runtime_error("cannot read " + o.run_dir + "/spec.pbtxt");
      std::stringstream text;
      text << in.rdbuf();
      if (!google::protobuf::TextFormat::ParseFromString(text.str(), &spec)) {
        throw std::runtime_error(o.run_dir + "/spec.pbtxt: not an ExperimentSpec");
      }
    }
    if (spec.robots_size() < 1 || spec.robots(0).kind() != direx::SPHERE) {
      throw std::runtime_error("the switch and blend tests need a sphere as robot 0");
    }
    const uint32_t robot = spec.robots(0).id();
    const direx::Model model =
        direx::learner::LoadModelFile(o.run_dir + "/model_" + std::to_string(robot) + ".pb");
    const double dt = spec.sim().control_dt() > 0 ? spec.sim().control_dt() : 0.01;
    const double L = spec.sim().sphere().diameter() > 0 ? spec.sim().sphere().diameter() : 1.0;
    const double play_s = spec.player().tour_play_s() > 0 ? spec.player().tour_play_s() : 60.0;
    const double settle_s = std::min(o.settle_s, play_s / 6);
    const int play = static_cast<int>(std::lround(play_s / dt));
    const int settle = static_cast<int>(std::lround(settle_s / dt));
    const int morph = static_cast<int>(std::lround(o.morph_s / dt));
    const int K = model.primitives_size();

    direx::sim::World world(spec.sim(), direx::sim::RobotKind::kSphere,
                            direx::derive_seed(spec.seed(), "sim", robot));
    direx::learner::PrimitivePlayer player(direx::learner::NetworkFromProto(model),
                                           world.numSensors(), world.numMotors());
    auto tour_seed = [&](uint64_t k) {
      return direx::derive_seed(spec.seed(), "player_tour",
                                static_cast<uint64_t>(robot) * 1000 + k);
    };

    json out = {{"run", o.run_dir},       {"seed", spec.seed()},    {"primitives", K},
                {"morph_s", o.morph_s},   {"before_s", o.before_s}, {"after_s", o.after_s},
                {"window_s", o.window_s}, {"stay_s", o.stay_s},     {"settle_s", settle_s},
                {"play_s", play_s}};
    const int window = std::max(1, static_cast<int>(std::lround(o.window_s / dt)));
    const int stay = static_cast<int>(std::lround(o.stay_s / dt));
    const int every = std::max(1, static_cast<int>(std::lround(o.check_every_s / dt)));
    std::vector<Descriptor> targets, replays;
    json prims = json::array();
    for (int k = 0; k < K; ++k) {
      targets.push_back(Target(model.primitives(k)));
      player.Select(k, 0);
      Episode e(world, player, tour_seed(static_cast<uint64_t>(k)), dt);
      e.Play(play);
      const Descriptor r =
          direx::monitor::DescribeSphereRange(e.trajectory(), settle, e.steps(), L);
      replays.push_back(r);
      prims.push_back({{"index", k},
                       {"behaviour", DescriptorJson(targets.back())},
                       {"replay", DescriptorJson(r)},
                       {"reproduces", direx::monitor::Reproduces(r, targets.back())},
                       {"axis_error_deg", direx::monitor::AxisAngleDeg(r, targets.back())},
                       // The control for a switch's reach time: the same rule from rest.
                       {"reach_from_rest_s", ReachTime(e.trajectory(), 0, e.steps(), window, stay,
                                                       every, targets.back(), L, dt)}});
    }
    out["replays"] = prims;

    // Switches.
    json switches = json::array();
    const int before = static_cast<int>(std::lround(o.before_s / dt));
    const int after = static_cast<int>(std::lround(o.after_s / dt));
    for (int a = 0; a < K; ++a) {
      for (int b = 0; b < K; ++b) {
        if (a == b) continue;
        player.Select(a, 0);
        Episode e(world, player, tour_seed(static_cast<uint64_t>(100 + a * K + b)), dt);
        e.Play(before);
        const Descriptor pre =
            direx::monitor::DescribeSphereRange(e.trajectory(), before - 10 * window, before, L);
        player.Select(b, morph);
        e.Play(after);
        // Window ends every `every` steps from the switch on; matches against both targets.
        std::vector<int> ends;
        std::vector<char> to_behaviour, to_replay;
        json trace = json::array();
        for (int end = before; end <= before + after; end += every) {
          const Descriptor w =
              direx::monitor::DescribeSphereRange(e.trajectory(), end - window, end, L);
          ends.push_back(end);
          to_behaviour.push_back(
              direx::monitor::Reproduces(w, targets[static_cast<std::size_t>(b)]));
          to_replay.push_back(direx::monitor::Reproduces(w, replays[static_cast<std::size_t>(b)]));
          if ((end - before) % (5 * every) == 0) {
            trace.push_back(
                {(end - before) * dt, w.speed,
                 direx::monitor::AxisAngleDeg(w, targets[static_cast<std::size_t>(b)]),
                 direx::monitor::AxisAngleDeg(w, replays[static_cast<std::size_t>(b)])});
          }
        }
        auto reach = [&](const std::vector<char>& match) -> json {
          const int stay_checks = stay / every;
          for (std::size_t i = 0; i + static_cast<std::size_t>(stay_checks) < match.size(); ++i) {
            bool all = true;
            for (int j = 0; j <= stay_checks && all; ++j)
              all = match[i + static_cast<std::size_t>(j)];
            if (all) return (ends[i] - before) * dt;
          }
          return nullptr;
        };
        const Descriptor post = direx::monitor::DescribeSphereRange(
            e.trajectory(), before + after - 10 * window, before + after, L);
        switches.push_back({{"from", a},
                            {"to", b},
                            {"before_switch", DescriptorJson(pre)},
                            {"from_reproduced_before_switch",
                             direx::monitor::Reproduces(pre, targets[static_cast<std::size_t>(a)])},
                            {"end", DescriptorJson(post)},
                            {"reach_behaviour_s", reach(to_behaviour)},
                            {"reach_replay_s", reach(to_replay)},
                            {"trace", trace}});
      }
    }
    out["switches"] = switches;

    // Blends from rest.
    json blends = json::array();
    const double mus[] = {0.0, 0.25, 0.5, 0.75, 1.0};
    for (int a = 0; a < K; ++a) {
      for (int b = a + 1; b < K; ++b) {
        json points = json::array();
        int i = 0;
        for (double mu : mus) {
          Eigen::VectorXd w = Eigen::VectorXd::Zero(K);
          w[a] = 1.0 - mu;
          w[b] = mu;
          player.Blend(w, 0);
          Episode e(world, player, tour_seed(static_cast<uint64_t>(10000 + (a * K + b) * 10 + i)),
                    dt);
          e.Play(play);
          const Descriptor d =
              direx::monitor::DescribeSphereRange(e.trajectory(), settle, e.steps(), L);
          points.push_back({{"mu", mu}, {"descriptor", DescriptorJson(d)}});
          ++i;
        }
        blends.push_back({{"a", a}, {"b", b}, {"points", points}});
      }
    }
    out["blends"] = blends;

    const std::string text = out.dump(1);
    if (o.out.empty()) {
      std::cout << text << "\n";
    } else {
      std::ofstream f(o.out);
      f << text << "\n";
      if (!f) throw std::runtime_error("cannot write " + o.out);
    }
  } catch (const std::exception& e) {
    std::cerr << "switch_blend: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
