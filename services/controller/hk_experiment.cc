// direx-hk-experiment: the sphere or the hexapod under homeokinesis, in one process, for a
// list of seeds. Writes a per-step CSV and PNG plots (gnuplot) per seed, and a summary.
// Results and the commands that produced them: docs/results/controller.md.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "services/controller/closed_loop.h"
#include "services/runtime/describe.h"

namespace {

using namespace direx::controller;
namespace fs = std::filesystem;

// "1-10", "3", "1,4,7" or mixtures like "1-3,9".
std::vector<std::uint64_t> ParseSeeds(const std::string& text) {
  std::vector<std::uint64_t> seeds;
  std::stringstream in(text);
  std::string part;
  while (std::getline(in, part, ',')) {
    if (part.empty()) continue;
    const auto dash = part.find('-');
    try {
      if (dash == std::string::npos) {
        seeds.push_back(std::stoull(part));
      } else {
        const auto lo = std::stoull(part.substr(0, dash));
        const auto hi = std::stoull(part.substr(dash + 1));
        if (hi < lo || hi - lo > 100000) throw std::invalid_argument("range");
        for (auto s = lo; s <= hi; ++s) seeds.push_back(s);
      }
    } catch (const std::exception&) {
      throw std::invalid_argument("--seeds: cannot parse '" + part + "'");
    }
  }
  if (seeds.empty()) throw std::invalid_argument("--seeds: no seed given");
  return seeds;
}

double MedianOf(std::vector<double> v, bool* all_finite = nullptr) {
  std::vector<double> f;
  for (double d : v)
    if (std::isfinite(d)) f.push_back(d);
  if (all_finite) *all_finite = f.size() == v.size();
  if (f.empty()) return std::nan("");
  std::sort(f.begin(), f.end());
  const std::size_t k = f.size();
  return k % 2 ? f[k / 2] : 0.5 * (f[k / 2 - 1] + f[k / 2]);
}

std::string MinMax(const std::vector<double>& v) {
  double lo = INFINITY, hi = -INFINITY;
  for (double d : v) {
    if (!std::isfinite(d)) continue;
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.3g..%.3g", lo, hi);
  return buf;
}

void RunGnuplot(const std::string& script_path) {
  const std::string cmd = "gnuplot '" + script_path + "' 2>/dev/null";
  if (std::system(cmd.c_str()) != 0) {
    std::cerr << "warning: gnuplot failed on " << script_path << "\n";
  }
}

// One PNG per seed: speed, TLE, motors (and joint angles for the hexapod).
void PlotSeed(const fs::path& csv, const fs::path& png, bool hexapod, int num_motors,
              int num_sensors, double threshold, int every,
              const std::vector<double>& switch_times = {}) {
  const fs::path gp = fs::path(png).replace_extension(".gp");
  std::ofstream s(gp);
  s << "set terminal pngcairo size 800,720 font ',9'\n"
    << "set output '" << png.string() << "'\n"
    << "set datafile separator ','\nset key outside right samplen 2\n"
    << "set multiplot layout 3,1\nset lmargin 10\nset rmargin 16\n";
  // Changes of the rolling axis (sphere): dashed vertical lines in every panel.
  for (double t : switch_times) {
    s << "set arrow from " << t << ", graph 0 to " << t
      << ", graph 1 nohead dt 3 lc rgb '#cc0000'\n";
  }
  // Column numbers: 1 t, 2 tle, 3 xi_sq, 4 tle_mean, 5 xi_sq_mean, then y, x, px..
  const int y0 = 6, x0 = 6 + num_motors, px = x0 + num_sensors;
  if (hexapod) {
    s << "set ylabel 'distance [m]'\n"
      << "plot '" << csv.string() << "' every " << every
      << " using 1:(sqrt(($" << px << ")**2+($" << px + 1 << ")**2)) with lines title '|p_xy|'"
      << ", '' every " << every << " using 1:" << px + 4 << " with lines title 'v(5 s)'\n";
  } else {
    s << "set ylabel 'speed [m/s]'\n"
      << "plot '" << csv.string() << "' every " << every << " using 1:" << px + 3
      << " with lines lc rgb '#bbbbbb' title '|v_xy|', '' every " << every << " using 1:"
      << px + 4 << " with lines lw 2 title 'v(5 s)', " << threshold
      << " with lines dt 2 title 'threshold'\n";
  }
  s << "set logscale y\nset ylabel 'E, |xi|^2'\n"
    << "plot '" << csv.string() << "' every " << every
    << " using 1:2 with lines lc rgb '#aaaaff' title 'E', '' every " << every
    << " using 1:4 with lines lw 2 lc rgb 'blue' title 'E (10 s)', '' every " << every
    << " using 1:5 with lines lw 2 lc rgb 'red' title '|xi|^2 (10 s)'\n"
    << "unset logscale y\n";
  const int shown = hexapod ? 6 : num_motors;
  s << "set xlabel 't [s]'\nset ylabel '" << (hexapod ? "joint q/limit (legs 0-2)" : "motors y")
    << "'\nset yrange [-1.1:1.1]\nplot ";
  for (int j = 0; j < shown; ++j) {
    const int col = hexapod ? x0 + j : y0 + j;
    s << (j ? ", " : "") << "'" << csv.string() << "' every " << every << " using 1:" << col
      << " with lines title '" << (hexapod ? "x" : "y") << j << "'";
  }
  s << "\nunset multiplot\n";
  s.close();
  RunGnuplot(gp.string());
}

// One PNG over all seeds: the 5-s window speed (sphere) or distance (hexapod).
void PlotOverview(const std::vector<fs::path>& csvs, const std::vector<std::uint64_t>& seeds,
                  const fs::path& png, bool hexapod, int col_speed, int col_px,
                  double threshold, int every) {
  const fs::path gp = fs::path(png).replace_extension(".gp");
  std::ofstream s(gp);
  s << "set terminal pngcairo size 800,360 font ',9'\n"
    << "set output '" << png.string() << "'\n"
    << "set datafile separator ','\nset key outside right samplen 2\nset xlabel 't [s]'\n";
  if (hexapod) {
    s << "set ylabel 'trunk distance from start [m]'\nplot ";
  } else {
    s << "set ylabel 'v(5 s) [m/s]'\nplot " << threshold
      << " with lines dt 2 lc rgb 'black' title 'threshold', ";
  }
  for (std::size_t i = 0; i < csvs.size(); ++i) {
    s << (i ? ", " : "") << "'" << csvs[i].string() << "' every " << every << " using 1:";
    if (hexapod) {
      s << "(sqrt(($" << col_px << ")**2+($" << col_px + 1 << ")**2))";
    } else {
      s << col_speed;
    }
    s << " with lines title 'seed " << seeds[i] << "'";
  }
  s << "\n";
  s.close();
  RunGnuplot(gp.string());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Runs the sphere or the hexapod under homeokinesis in one process (no DDS) for a list "
      "of seeds. Per seed: <out>/<robot>_seed<k>.csv (t, TLE E, |xi|^2, their 10-s means, "
      "motors y, sensors x as the controller saw them, position, speed, 5-s window speed) "
      "and <robot>_seed<k>.png; over all seeds: summary.csv and overview.png.\n"
      "Example: direx-hk-experiment --robot sphere --seeds 1-10 --seconds 60 --out runs/hk"};
  std::string robot = "sphere", form = "sox", seeds_text = "1", out_dir = "runs/hk";
  std::string noise_kind = "colored";
  double seconds = 60, eps_c = -1, eps_a = -1, init_c = std::nan(""), sense = 1.0, damping = 1e-5;
  double causeaware = -1, creativity = 0, noise = 0.1, noise_tau = 0.25, control_dt = 0.01;
  double window = 5.0, threshold = 0.2, adapt_rate = 0, sim_step = 0;
  bool logarithmic = false, extended = true, plots = true, quiet = false, use_sd = false;
  bool speed_sensors = true, fixed_start = false;
  int root_e = 0, loga_e = 0, decimate = 1, warmup = -1;
  app.add_option("--robot", robot, "sphere | hexapod")->check(CLI::IsMember({"sphere", "hexapod"}))->capture_default_str();
  app.add_option("--form", form, "sox (sensor space, spec 1.2) | motor (InvertMotorNStep form, spec 1.3)")->check(CLI::IsMember({"sox", "motor"}))->capture_default_str();
  app.add_option("--seconds", seconds, "simulated seconds per seed")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--seeds", seeds_text, "seeds: '1-10', '3', '1,4,7'")->capture_default_str();
  app.add_option("--out", out_dir, "output directory (created)")->capture_default_str();
  app.add_option("--eps-c", eps_c, "controller learning rate (default: form default 0.1)");
  app.add_option("--eps-a", eps_a, "model learning rate (default: form default 0.1)");
  app.add_option("--init-c", init_c, "initial C = c0*I (Sox initFeedbackStrength / motor c_init; default 1.0)");
  app.add_option("--sense", sense, "Sox: sense")->capture_default_str();
  app.add_option("--damping", damping, "Sox: damping")->capture_default_str();
  app.add_option("--causeaware", causeaware, "Sox: causeaware (default 0.01 with the extended model, else 0)");
  app.add_option("--creativity", creativity, "Sox: creativity")->capture_default_str();
  app.add_option("--logarithmic", logarithmic, "Sox: minimise log E")->capture_default_str();
  app.add_option("--extended-model", extended, "Sox: learn S")->capture_default_str();
  app.add_option("--root-e", root_e, "motor: rootE bits (thesis: 3)")->capture_default_str();
  app.add_option("--loga-e", loga_e, "motor: logaE bits")->capture_default_str();
  app.add_option("--adapt-rate", adapt_rate, "motor: eps_c adaptation rate (thesis sphere: 0.001)")->capture_default_str();
  app.add_option("--use-sd", use_sd, "motor: derivative model term S_D (thesis: true)")->capture_default_str();
  app.add_option("--warmup", warmup, "warm-up steps (-1: form default 10 / 50)")->capture_default_str();
  app.add_option("--noise", noise, "sensor noise strength sigma (0 = off)")->capture_default_str();
  app.add_option("--noise-tau", noise_tau, "tau of ColorUniformNoise (thesis sphere: 0.25)")->capture_default_str();
  app.add_option("--noise-kind", noise_kind, "colored | white | none")->check(CLI::IsMember({"colored", "white", "none"}))->capture_default_str();
  app.add_option("--control-dt", control_dt, "control period [s] (100 Hz default)")->capture_default_str();
  app.add_option("--sim-step", sim_step, "fixed integrator step [s] (0: the sim's default)")->capture_default_str();
  app.add_option("--speed-sensors", speed_sensors, "sphere: add the 3 body angular-velocity sensors (n = 6, as the thesis)")->capture_default_str();
  app.add_option("--fixed-start", fixed_start, "start upright at the origin instead of a seeded random orientation")->capture_default_str();
  app.add_option("--window", window, "window of the coherent-speed measure [s]")->capture_default_str();
  app.add_option("--threshold", threshold, "onset threshold of the window speed [m/s]")->capture_default_str();
  app.add_option("--decimate", decimate, "write every k-th step to the CSV")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--plots", plots, "write PNG plots with gnuplot")->capture_default_str();
  app.add_flag("--quiet", quiet, "no progress line");
  bool describe = false;
  app.add_flag("--describe", describe, "Print this tool's topics (none: it runs in one process) as JSON and exit");
  CLI11_PARSE(app, argc, argv);
  if (describe) {
    std::cout << direx::describe_json("direx-hk-experiment") << std::endl;
    return 0;
  }

  try {
    const std::vector<std::uint64_t> seeds = ParseSeeds(seeds_text);
    const bool hexapod = robot == "hexapod";
    LoopConfig cfg;
    cfg.world = direx::sim::defaultParams(hexapod ? direx::sim::RobotKind::kHexapod
                                                  : direx::sim::RobotKind::kSphere);
    cfg.world.control_dt = control_dt;
    cfg.world.sensor_noise = 0.0;  // the noise lives in our wiring
    cfg.world.sphere.angular_velocity_sensors = speed_sensors;
    cfg.world.fixed_start = fixed_start;
    if (sim_step > 0) cfg.world.integrator.fixed_step = sim_step;
    cfg.seconds = seconds;
    Params& p = cfg.controller;
    p.form = form == "sox" ? Form::kSox : Form::kMotorSpace;
    p.warmup_steps = warmup;
    if (p.form == Form::kSox) {
      if (eps_c >= 0) p.sox.eps_c = eps_c;
      if (eps_a >= 0) p.sox.eps_a = eps_a;
      if (!std::isnan(init_c)) p.sox.init_feedback_strength = init_c;
      p.sox.sense = sense;
      p.sox.damping = damping;
      p.sox.creativity = creativity;
      p.sox.logarithmic = logarithmic;
      p.sox.use_extended_model = extended;
      p.sox.causeaware = causeaware >= 0 ? causeaware : (extended ? 0.01 : 0.0);
    } else {
      if (eps_c >= 0) p.motor.eps_c = eps_c;
      if (eps_a >= 0) p.motor.eps_a = eps_a;
      if (!std::isnan(init_c)) p.motor.c_init = init_c;
      p.motor.root_e = root_e;
      p.motor.loga_e = loga_e;
      p.motor.adapt_rate = adapt_rate;
      p.motor.use_sd = use_sd;
    }
    cfg.noise.kind = noise_kind == "none"    ? SensorNoiseParams::Kind::kNone
                     : noise_kind == "white" ? SensorNoiseParams::Kind::kWhiteUniform
                                             : SensorNoiseParams::Kind::kColoredUniform;
    cfg.noise.strength = noise;
    cfg.noise.tau = noise_tau;
    cfg.noise.Validate();
    {
      // Fail before any run if a parameter is out of range (sizes come from the robot).
      Params check = p;
      check.num_sensors = check.num_motors = 1;
      check.Validate();
    }

    fs::create_directories(out_dir);
    // The resolved configuration, saved with the results.
    {
      std::ofstream resolved(fs::path(out_dir) / "config.txt");
      resolved << "command:";
      for (int i = 0; i < argc; ++i) resolved << ' ' << argv[i];
      resolved << "\n" << app.config_to_str(true, false);
      const Params& q = cfg.controller;
      resolved << "# resolved controller\nform=" << FormName(q.form) << "\nwarmup="
               << q.EffectiveWarmup() << "\ns4delay=" << q.s4delay << "\ns4avg=" << q.s4avg
               << "\nrunning_mean_s=" << q.running_mean_s << "\n";
      if (q.form == Form::kSox) {
        resolved << "sox.eps_c=" << q.sox.eps_c << "\nsox.eps_a=" << q.sox.eps_a
                 << "\nsox.init_feedback_strength=" << q.sox.init_feedback_strength
                 << "\nsox.sense=" << q.sox.sense << "\nsox.creativity=" << q.sox.creativity
                 << "\nsox.damping=" << q.sox.damping << "\nsox.causeaware=" << q.sox.causeaware
                 << "\nsox.harmony=" << q.sox.harmony << "\nsox.logarithmic=" << q.sox.logarithmic
                 << "\nsox.use_extended_model=" << q.sox.use_extended_model
                 << "\nsox.clip_model=" << q.sox.clip_model
                 << "\nsox.clip_controller=" << q.sox.clip_controller << "\n";
      } else {
        resolved << "motor.eps_c=" << q.motor.eps_c << "\nmotor.eps_a=" << q.motor.eps_a
                 << "\nmotor.c_init=" << q.motor.c_init << "\nmotor.root_e=" << q.motor.root_e
                 << "\nmotor.loga_e=" << q.motor.loga_e << "\nmotor.adapt_rate=" << q.motor.adapt_rate
                 << "\nmotor.use_s=" << q.motor.use_s << "\nmotor.use_sd=" << q.motor.use_sd
                 << "\nmotor.squash_size=" << q.motor.squash_size << "\nmotor.noise_b=" << q.motor.noise_b
                 << "\n";
      }
      resolved << "noise.kind=" << noise_kind << "\nnoise.strength=" << cfg.noise.strength
               << "\nnoise.tau=" << cfg.noise.tau << "\nworld.control_dt=" << cfg.world.control_dt
               << "\nworld.fixed_step=" << cfg.world.integrator.fixed_step
               << "\nworld.fixed_start=" << cfg.world.fixed_start << "\n";
    }
    std::ofstream summary(fs::path(out_dir) / "summary.csv");
    if (!summary) throw std::runtime_error("cannot write " + out_dir + "/summary.csv");
    if (hexapod) {
      summary << "seed,mean_amplitude,min_amplitude,max_amplitude,mean_abs_corr,pc1,pc2,"
                 "net_distance,path_length,mean_speed,upright_fraction,freq_hz,tle_median,"
                 "divergences,nonfinite\n";
    } else {
      summary << "seed,onset_s,rolling_fraction,mean_speed,net_distance,path_length,"
                 "tle_median,tle_rolling_median,tle_switch_median,axis_switches,"
                 "max_motor_amplitude,divergences,nonfinite,onset_half_threshold_s,"
                 "onset_double_threshold_s,tle_rolling_mean,tle_switch_mean\n";
    }
    std::vector<fs::path> csvs;
    std::vector<double> col_a, col_b, col_c, col_d, col_e, col_f, onset_half, onset_double, upright, switch_ratio;
    int num_motors = 0, num_sensors = 0;
    for (std::size_t si = 0; si < seeds.size(); ++si) {
      cfg.seed = seeds[si];
      const auto wall0 = std::chrono::steady_clock::now();
      ProgressFn progress = nullptr;
      if (!quiet) {
        progress = [&](std::size_t k, std::size_t total, const Trajectory& tr) {
          const double wall =
              std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
          const std::vector<double> ws = WindowSpeed(tr, window);
          std::fprintf(stderr, "\r[seed %llu  %zu/%zu]  t %6.1f/%.0f s  RTF %5.1fx  E(10 s) %.3g  v(5 s) %.3f m/s   ",
                       static_cast<unsigned long long>(cfg.seed), si + 1, seeds.size(),
                       tr.t.back(), seconds, tr.t.back() / std::max(wall, 1e-9),
                       tr.tle_mean.back(), std::isfinite(ws.back()) ? ws.back() : 0.0);
          (void)k;
          (void)total;
        };
      }
      const Trajectory tr = RunClosedLoop(cfg, progress, static_cast<std::size_t>(std::llround(1.0 / control_dt)));
      if (!quiet) std::fprintf(stderr, "\n");
      num_motors = tr.num_motors;
      num_sensors = tr.num_sensors;
      const fs::path csv = fs::path(out_dir) / (robot + "_seed" + std::to_string(cfg.seed) + ".csv");
      WriteCsv(tr, window, csv.string(), decimate);
      csvs.push_back(csv);
      const std::uint64_t nonfinite = tr.nonfinite_steps;
      if (hexapod) {
        const HexapodSummary h = SummariseHexapod(tr);
        summary << cfg.seed << ',' << h.mean_amplitude << ',' << h.min_amplitude << ','
                << h.max_amplitude << ',' << h.mean_abs_correlation << ',' << h.pc1_fraction
                << ',' << h.pc2_fraction << ',' << h.net_distance << ',' << h.path_length << ','
                << h.mean_speed << ',' << h.upright_fraction << ',' << h.dominant_freq_hz << ','
                << MedianOf(tr.tle) << ',' << tr.divergences << ',' << nonfinite << '\n';
        col_a.push_back(h.mean_amplitude);
        col_b.push_back(h.mean_abs_correlation);
        col_c.push_back(h.pc2_fraction);
        col_d.push_back(h.net_distance);
        col_e.push_back(h.path_length);
        col_f.push_back(h.dominant_freq_hz);
        upright.push_back(h.upright_fraction);
      } else {
        const SphereSummary s = SummariseSphere(tr, window, threshold);
        summary << cfg.seed << ',' << s.onset_s << ',' << s.rolling_fraction << ','
                << s.mean_speed << ',' << s.net_distance << ',' << s.path_length << ','
                << s.tle_median << ',' << s.tle_rolling_median << ',' << s.tle_switch_median
                << ',' << s.axis_switches << ',' << s.max_motor_amplitude << ','
                << tr.divergences << ',' << nonfinite << ','
                << OnsetTime(tr, window, 0.5 * threshold) << ','
                << OnsetTime(tr, window, 2.0 * threshold) << ',' << s.tle_rolling_mean << ','
                << s.tle_switch_mean << '\n';
        switch_ratio.push_back(s.tle_switch_mean / s.tle_rolling_mean);
        onset_half.push_back(OnsetTime(tr, window, 0.5 * threshold));
        onset_double.push_back(OnsetTime(tr, window, 2.0 * threshold));
        col_a.push_back(s.onset_s);
        col_b.push_back(s.rolling_fraction);
        col_c.push_back(s.mean_speed);
        col_d.push_back(s.tle_rolling_median);
        col_e.push_back(s.tle_switch_median);
        col_f.push_back(s.max_motor_amplitude);
      }
      summary.flush();
      if (plots) {
        const std::vector<double> switches =
            hexapod ? std::vector<double>{} : SummariseSphere(tr, window, threshold).switch_times;
        PlotSeed(csv, fs::path(csv).replace_extension(".png"), hexapod, tr.num_motors,
                 tr.num_sensors, threshold, std::max(1, 5 / decimate), switches);
      }
    }
    const int col_px = 6 + num_motors + num_sensors;
    if (plots) {
      PlotOverview(csvs, seeds, fs::path(out_dir) / "overview.png", hexapod, col_px + 4, col_px,
                   threshold, std::max(1, 10 / decimate));
    }
    // Summary over seeds: median and min..max.
    std::printf("%s, form %s, %zu seeds x %.0f s, n=%d m=%d\n", robot.c_str(), form.c_str(),
                seeds.size(), seconds, num_sensors, num_motors);
    if (hexapod) {
      std::printf("  joint amplitude (p95-p5)/2  median %.3f  (%s)\n", MedianOf(col_a), MinMax(col_a).c_str());
      std::printf("  mean |corr| between joints  median %.3f  (%s)\n", MedianOf(col_b), MinMax(col_b).c_str());
      std::printf("  variance in first 2 PCs     median %.3f  (%s)\n", MedianOf(col_c), MinMax(col_c).c_str());
      std::printf("  net distance [m]            median %.3f  (%s)\n", MedianOf(col_d), MinMax(col_d).c_str());
      std::printf("  path length [m]             median %.3f  (%s)\n", MedianOf(col_e), MinMax(col_e).c_str());
      std::printf("  dominant frequency [Hz]     median %.3f  (%s)\n", MedianOf(col_f), MinMax(col_f).c_str());
      std::printf("  upright fraction            median %.3f  (%s)\n", MedianOf(upright), MinMax(upright).c_str());
    } else {
      int within20 = 0;
      for (double o : col_a) within20 += std::isfinite(o) && o <= 20.0 ? 1 : 0;
      std::printf("  onset (v(%.0f s) >= %.2f m/s): %d/%zu seeds within 20 s; median %.2f s (%s; NaN = never)\n",
                  window, threshold, within20, seeds.size(), MedianOf(col_a), MinMax(col_a).c_str());
      auto count20 = [](const std::vector<double>& v) {
        int k = 0;
        for (double o : v) k += std::isfinite(o) && o <= 20.0 ? 1 : 0;
        return k;
      };
      std::printf("  onset at %.2f m/s: %d within 20 s, median %.2f s (%s); at %.2f m/s: %d within 20 s, median %.2f s (%s)\n",
                  0.5 * threshold, count20(onset_half), MedianOf(onset_half), MinMax(onset_half).c_str(),
                  2 * threshold, count20(onset_double), MedianOf(onset_double), MinMax(onset_double).c_str());
      std::printf("  rolling fraction            median %.3f  (%s)\n", MedianOf(col_b), MinMax(col_b).c_str());
      std::printf("  mean speed [m/s]            median %.3f  (%s)\n", MedianOf(col_c), MinMax(col_c).c_str());
      std::printf("  TLE median, rolling         median %.3g  (%s)\n", MedianOf(col_d), MinMax(col_d).c_str());
      std::printf("  TLE median, near switches   median %.3g  (%s)\n", MedianOf(col_e), MinMax(col_e).c_str());
      std::printf("  mean TLE near switches / mean TLE while rolling: median %.3g  (%s)\n", MedianOf(switch_ratio), MinMax(switch_ratio).c_str());
      std::printf("  max motor amplitude         median %.3f  (%s)\n", MedianOf(col_f), MinMax(col_f).c_str());
    }
    std::printf("  written: %s/summary.csv\n", out_dir.c_str());
  } catch (const std::exception& e) {
    std::cerr << "direx-hk-experiment: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
