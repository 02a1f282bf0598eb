#include "learner/cli/experiments.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <limits>
#include <random>
#include <stdexcept>

#include "learner/metrics.h"
#include "learner/signals.h"

namespace direx::learner::cli {

Eigen::RowVectorXd MakePattern(const std::string& name, int length, std::uint64_t seed) {
  if (name == "mg") return MackeyGlass(length, seed);
  if (name == "lf") return Sine(length, kLowFrequencyPeriod);
  if (name == "hf") return Sine(length, kHighFrequencyPeriod);
  if (name == "sum") return SineMackeyGlassSum(length, seed);
  if (name == "sine1") return Sine(length, 8.8342522);
  if (name == "sine2") return Sine(length, 9.8342522);
  if (name == "p5") return Periodic5(length, seed, false);
  if (name == "p5noisy") return Periodic5(length, seed, true);
  throw std::invalid_argument("pattern: unknown name '" + name +
                              "' (mg, lf, hf, sum, sine1, sine2, p5, p5noisy)");
}

bool IsPeriodic(const std::string& name) { return name != "mg" && name != "sum"; }

Stats Summarise(std::vector<double> v) {
  Stats s;
  s.n = static_cast<int>(v.size());
  if (v.empty()) return s;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  s.median = n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
  s.min = v.front();
  s.max = v.back();
  return s;
}

void Progress(const std::string& label, int i, int n) {
  std::cerr << "\r" << label << " " << i << "/" << n << std::flush;
  if (i == n) std::cerr << "\r" << std::string(label.size() + 16, ' ') << "\r" << std::flush;
}

EsnParams DefaultEsnParams(const std::string& pattern, int size) {
  EsnParams p;
  p.reservoir_size = size;
  p.washout = 500;
  p.readout_uses_bias = true;
  p.readout_uses_input = true;
  if (pattern == "lf") {
    // The slow sine (period ~105): a slow reservoir (leak 0.1) whose time
    // scale matches the pattern, a small radius, a tiny ridge.
    p.leak_rate = 0.1;
    p.spectral_radius = 0.5;
    p.input_scaling = 0.5;
    p.bias_scaling = 0.2;
    p.ridge = 1e-9;
  } else if (pattern == "hf" || pattern == "sine1" || pattern == "sine2") {
    // Fast sines: no leak, a tiny ridge keeps the oscillator exact.
    p.leak_rate = 1.0;
    p.spectral_radius = 0.8;
    p.input_scaling = 0.2;
    p.bias_scaling = 0.2;
    p.ridge = 1e-10;
  } else {
    // Mackey-Glass (and the sum): Lukoševičius' leak and scalings; at N = 100
    // a radius of 1.1 and ridge 1e-5 keep every seed stable.
    p.leak_rate = 0.3;
    p.spectral_radius = size >= 1000 ? 1.25 : 1.1;
    p.input_scaling = 0.5;
    p.bias_scaling = 0.5;
    p.ridge = size >= 1000 ? 1e-8 : 1e-5;
  }
  return p;
}

EsnResult RunEsn(const EsnParams& params_in, const std::string& pattern,
                 const EsnProtocol& protocol, std::uint64_t seed) {
  EsnParams params = params_in;
  params.seed = seed;
  const int longest = *std::max_element(protocol.horizons.begin(), protocol.horizons.end());
  const int total = params.washout + protocol.train + longest;
  const Eigen::RowVectorXd s = MakePattern(pattern, total, seed);
  const int t_end = params.washout + protocol.train;
  EsnState state;
  const EsnModel model = TrainPredictor(MakeReservoir(params), s.leftCols(t_end), &state);
  state.y = s.col(t_end - 1);
  Eigen::MatrixXd out(1, longest);
  Generate(model, state, out);
  const Eigen::RowVectorXd truth = s.segment(t_end, longest);
  EsnResult r;
  for (int h : protocol.horizons) {
    const double e = Nrmse(truth.leftCols(h), out.leftCols(h));
    r.nrmse.push_back(std::isfinite(e) ? e : std::numeric_limits<double>::infinity());
  }
  r.stable = out.allFinite() && out.cwiseAbs().maxCoeff() < 10.0;
  r.valid_steps = ValidSteps(truth, out);
  if (IsPeriodic(pattern) && longest > 240 && r.stable) {
    r.aligned = PhaseAlignedNrmse(s.segment(t_end, 40), out.rightCols(200)).nrmse;
  }
  return r;
}

ConceptorProtocol DefaultConceptorProtocol(bool all_in_one) {
  ConceptorProtocol c;
  EsnParams& p = c.reservoir;
  p.reservoir_size = 100;
  // A leak of 0.3 gives the reservoir a time scale between the fast sine
  // (period 7.3) and the slow one (period 104.7), and a small input scaling
  // keeps the units near their linear range: that is what lets the slow
  // sine coexist with the others in one reservoir.
  p.leak_rate = 0.3;
  p.spectral_radius = 1.0;
  p.input_scaling = 0.3;
  p.bias_scaling = 0.2;
  p.density = 1.0;
  p.input_distribution = Distribution::kNormal;
  p.bias_distribution = Distribution::kNormal;
  c.loading.washout = 500;
  c.loading.ridge_W = 1e-6;
  c.loading.ridge_out = 1e-6;
  c.train = 2000;
  c.horizon = 84;
  c.validation_horizon = 84;
  (void)all_in_one;  // the same settings serve both protocols
  return c;
}

ConceptorResult RunConceptors(const ConceptorProtocol& c, const std::vector<std::string>& names,
                              std::uint64_t seed, ConceptorNetwork* network) {
  const int t_end = c.loading.washout + c.train;
  std::vector<Eigen::MatrixXd> full;
  for (size_t j = 0; j < names.size(); ++j)
    full.emplace_back(MakePattern(names[j], t_end + c.horizon, seed + 1000 * j));
  return RunConceptorsOn(c, full, names, seed, network);
}

ConceptorResult RunConceptorsOn(const ConceptorProtocol& c,
                                const std::vector<Eigen::MatrixXd>& full,
                                const std::vector<std::string>& names, std::uint64_t seed,
                                ConceptorNetwork* network, std::vector<Eigen::MatrixXd>* outputs) {
  if (full.empty() || full.size() != names.size())
    throw std::invalid_argument("patterns: need one name per pattern, and at least one");
  EsnParams params = c.reservoir;
  params.seed = seed;
  params.input_size = static_cast<int>(full[0].rows());
  const int t_end = c.loading.washout + c.train;
  std::vector<Eigen::MatrixXd> train;
  for (size_t j = 0; j < full.size(); ++j) {
    if (full[j].rows() != params.input_size)
      throw std::invalid_argument("pattern '" + names[j] + "': " + std::to_string(full[j].rows()) +
                                  " dimensions, the first pattern has " +
                                  std::to_string(params.input_size));
    if (full[j].cols() < t_end + c.horizon)
      throw std::invalid_argument(
          "pattern '" + names[j] + "': " + std::to_string(full[j].cols()) +
          " samples, need washout + train + horizon = " + std::to_string(t_end + c.horizon));
    train.emplace_back(full[j].leftCols(t_end));
  }
  const EsnModel reservoir = MakeReservoir(params);
  std::vector<DrivenStates> driven;
  ConceptorNetwork net =
      LoadPatterns(reservoir, train, names, std::vector<double>(names.size(), c.fixed_aperture),
                   c.loading, &driven);
  const auto grid = ApertureGrid(c.min_aperture, c.max_aperture, 4);
  ConceptorResult r;
  for (size_t j = 0; j < names.size(); ++j) {
    const int jj = static_cast<int>(j);
    if (c.criterion == "validation") {
      SelectApertureByValidation(net, jj, driven[j], grid, c.validation_horizon, 5);
    } else if (c.criterion == "norm") {
      SetAperture(net, jj, SelectApertureByNormGradient(net.primitives[j].R, grid));
    } else if (c.criterion == "attenuation") {
      SetAperture(
          net, jj,
          SelectApertureByAttenuation(net, jj, driven[j].X.col(driven[j].X.cols() - 1), grid));
    } else if (c.criterion != "fixed") {
      throw std::invalid_argument("criterion: unknown '" + c.criterion + "'");
    }
    ConceptorState state = MakeConceptorState(net);
    SelectPrimitive(net, state, jj);
    state.x = driven[j].X.col(driven[j].X.cols() - 1);
    Eigen::MatrixXd out(params.input_size, c.horizon);
    Regenerate(net, state, out);
    const double e = Nrmse(full[j].middleCols(t_end, c.horizon), out);
    r.nrmse.push_back(std::isfinite(e) ? e : std::numeric_limits<double>::infinity());
    r.apertures.push_back(net.primitives[j].aperture);
    if (outputs) outputs->push_back(std::move(out));
  }
  if (network) *network = std::move(net);
  return r;
}

namespace {

EsnParams JaegerReservoir(std::uint64_t seed, int n) {
  EsnParams p;
  p.reservoir_size = n;
  p.spectral_radius = 1.5;
  p.leak_rate = 1.0;
  p.input_scaling = 1.5;
  p.bias_scaling = 0.2;
  p.density = n <= 20 ? 1.0 : 10.0 / n;
  p.input_distribution = Distribution::kNormal;
  p.bias_distribution = Distribution::kNormal;
  p.seed = seed;
  return p;
}

// Regenerates `steps` steps from x0 = 0.5 N(0, 1) and aligns a 20-sample
// template of the pattern against the last 100 outputs.
double AlignedRegeneration(const ConceptorNetwork& net, int j, const Eigen::RowVectorXd& pattern,
                           std::uint64_t seed, int steps = 200) {
  ConceptorState s = MakeConceptorState(net);
  SelectPrimitive(net, s, j);
  std::mt19937_64 rng(seed * 7919 + static_cast<unsigned>(j));
  std::normal_distribution<double> g(0.0, 1.0);
  for (Eigen::Index i = 0; i < s.x.size(); ++i) s.x(i) = 0.5 * g(rng);
  Eigen::MatrixXd out(1, steps);
  Regenerate(net, s, out);
  if (!out.allFinite()) return std::numeric_limits<double>::infinity();
  return PhaseAlignedNrmse(pattern.segment(500, 20), out.rightCols(100)).nrmse;
}

}  // namespace

ConceptorResult RunJaegerDemo(std::uint64_t seed, const std::string& criterion, double aperture) {
  const EsnModel reservoir = MakeReservoir(JaegerReservoir(seed, 100));
  const std::vector<std::string> names = {"sine1", "sine2", "p5", "p5noisy"};
  std::vector<Eigen::MatrixXd> patterns;
  std::vector<Eigen::RowVectorXd> rows;
  for (const auto& n : names) {
    rows.push_back(MakePattern(n, 1500, seed));
    patterns.emplace_back(rows.back());
  }
  std::vector<DrivenStates> driven;
  // Jaeger's: washout 500, ρ_W 1e-4, ρ_out 1e-2 (raw); his aperture-criterion
  // demo uses ρ_out 1e-5, which the automatic-aperture runs follow.
  LoadingParams loading;
  if (criterion != "fixed") loading.ridge_out = 1e-5;
  ConceptorNetwork net = LoadPatterns(reservoir, patterns, names,
                                      {aperture, aperture, aperture, aperture}, loading, &driven);
  const auto grid = ApertureGrid(1.0, 1e6, 4);
  ConceptorResult r;
  for (int j = 0; j < 4; ++j) {
    const size_t jj = static_cast<size_t>(j);
    if (criterion == "validation") {
      // Phase-free validation on the training pattern from a random start
      // (seeded apart from the test's start).
      SelectApertureByAlignedValidation(net, j, rows[jj].segment(600, 20), grid, 200, seed + 555);
    } else if (criterion == "continuation") {
      SelectApertureByValidation(net, j, driven[jj], grid, 100, 5);
    } else if (criterion == "norm") {
      SetAperture(net, j, SelectApertureByNormGradient(net.primitives[jj].R, grid));
    } else if (criterion == "attenuation") {
      SetAperture(
          net, j,
          SelectApertureByAttenuation(net, j, driven[jj].X.col(driven[jj].X.cols() - 1), grid));
    }
    r.nrmse.push_back(AlignedRegeneration(net, j, rows[jj], seed));
    r.apertures.push_back(net.primitives[jj].aperture);
  }
  return r;
}

std::vector<double> RunMorph(std::uint64_t seed, const std::vector<double>& mus) {
  const EsnModel reservoir = MakeReservoir(JaegerReservoir(seed, 100));
  std::vector<DrivenStates> driven;
  ConceptorNetwork net =
      LoadPatterns(reservoir, {MakePattern("sine1", 1500, seed), MakePattern("sine2", 1500, seed)},
                   {"sine1", "sine2"}, {4.0, 4.0}, LoadingParams{}, &driven);
  std::vector<double> periods;
  for (double mu : mus) {
    ConceptorState s = MakeConceptorState(net);
    Eigen::VectorXd w(2);
    w << 1.0 - mu, mu;
    SelectBlend(net, s, w);
    s.x = driven[0].X.col(0);
    Eigen::MatrixXd out(1, 1000);
    Regenerate(net, s, out);
    periods.push_back(MeanPeriod(out.rightCols(800)));
  }
  return periods;
}

IncrementalResult RunIncremental(std::uint64_t seed, double aperture, int size,
                                 const LoadingParams& loading_in, int count, double input_scaling,
                                 const std::string& pattern_set) {
  // Jaeger's memory-management set-up (§3.11): N = 100, radius 1.5, input
  // scaling 1.5, bias 0.25, washout 100 (loading.washout), learn 100,
  // α = 1000, ρ_out = 0.01;
  // 16 patterns of which patterns 6-8 repeat patterns 1-3. Sine periods and
  // the periods of the random patterns follow his list.
  if (pattern_set != "jaeger" && pattern_set != "random" && pattern_set != "raw")
    throw std::invalid_argument("patterns: unknown set '" + pattern_set +
                                "' (jaeger, random, raw)");
  EsnParams p = JaegerReservoir(seed, size);
  p.bias_scaling = 0.25;
  p.input_scaling = input_scaling;
  ConceptorNetwork net;
  net.reservoir = MakeReservoir(p);
  const LoadingParams& loading = loading_in;
  if (loading.washout < 0) throw std::invalid_argument("washout must be >= 0");
  const int learn = 100, len = loading.washout + learn;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // A random periodic pattern: Jaeger's values (or seeded ones), scaled to
  // [-0.9, 0.9] as in his demo unless the set is "raw".
  auto periodic = [&](std::vector<double> v) {
    const int period = static_cast<int>(v.size());
    if (pattern_set != "jaeger")
      for (double& x : v) x = u(rng);
    if (pattern_set != "raw") {
      const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
      const double min = *lo, range = *hi - *lo;
      for (double& x : v) x = 1.8 * (x - min) / range - 0.9;
    }
    Eigen::RowVectorXd out(len);
    for (int t = 0; t < len; ++t) out(t) = v[static_cast<size_t>(t % period)];
    return out;
  };
  struct Item {
    std::string name;
    Eigen::RowVectorXd pattern;
  };
  // The values of Jaeger's demo (as listed in EchoTorch's memory-management
  // example, which reproduces his Matlab run); only their number matters for
  // the seeded sets.
  std::vector<Item> distinct = {
      {"sine10", Sine(len, 10)},
      {"sine15", Sine(len, 15)},
      {"per4", periodic({-0.4564, 0.6712, -2.3953, -2.1594})},
      {"per6", periodic({0.5329, 0.9621, 0.1845, 0.5099, 0.3438, 0.7697})},
      {"per7", periodic({0.8029, 0.4246, 0.2041, 0.0671, 0.1986, 0.2724, 0.5988})},
      {"sine12", Sine(len, 12)},
      {"sine5", Sine(len, 5)},
      {"sine6", Sine(len, 6)},
      {"per8", periodic({0.8731, 0.1282, 0.9582, 0.6832, 0.7420, 0.9829, 0.4161, 0.5316})},
      {"per7b", periodic({0.6792, 0.5129, 0.2991, 0.1054, 0.2849, 0.7689, 0.6408})},
      {"per3", periodic({1.4101, -0.0992, -0.0902})},
      {"sine11", Sine(len, 11)},
      {"per5", periodic({0.9, -0.0214, 0.0380, -0.9, 0.0666})}};
  const std::vector<int> order = {0, 1, 2, 3, 4, 0, 1, 2, 5, 6, 7, 8, 9, 10, 11, 12};
  IncrementalResult r;
  std::vector<DrivenStates> driven;
  std::vector<Eigen::RowVectorXd> used;
  for (int j = 0; j < count && j < static_cast<int>(order.size()); ++j) {
    const Item& item = distinct[static_cast<size_t>(order[static_cast<size_t>(j)])];
    DrivenStates d;
    LoadIncrementally(net, item.pattern, item.name, aperture, loading, &d);
    driven.push_back(std::move(d));
    used.push_back(item.pattern);
    r.quota.push_back(Quota(net));
    r.names.push_back(item.name);
  }
  // Test as Jaeger: 200 steps from the last training state, a 20-sample
  // template from just after the washout, aligned over the last 100 outputs.
  for (size_t j = 0; j < used.size(); ++j) {
    ConceptorState s = MakeConceptorState(net);
    SelectPrimitive(net, s, static_cast<int>(j));
    s.x = driven[j].X.col(driven[j].X.cols() - 1);
    Eigen::MatrixXd out(1, 200);
    Regenerate(net, s, out);
    r.nrmse.push_back(
        out.allFinite()
            ? PhaseAlignedNrmse(used[j].segment(loading.washout, 20), out.rightCols(100)).nrmse
            : std::numeric_limits<double>::infinity());
  }
  return r;
}

}  // namespace direx::learner::cli
