// Reproductions of the thesis' time-series experiments (chapter 4.2) and of
// Jaeger's demos, shared by the direx-esn subcommands.
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "learner/conceptor.h"
#include "learner/esn.h"

namespace direx::learner::cli {

/// A named test pattern: "mg", "lf", "hf", "sum" (thesis), "sine1", "sine2",
/// "p5", "p5noisy" (Jaeger's demo). `seed` seeds MG's history and the
/// random period-5 values.
Eigen::RowVectorXd MakePattern(const std::string& name, int length, std::uint64_t seed);
bool IsPeriodic(const std::string& name);

/// Median, min and max of a sample.
struct Stats {
  double median = 0, min = 0, max = 0;
  int n = 0;
};
Stats Summarise(std::vector<double> v);

/// Protocol of the ESN experiments: washout + train samples teacher forced,
/// then a closed-loop continuation of max(horizons) steps from the
/// post-training state, scored by standard NRMSE over the first h steps.
struct EsnProtocol {
  int train = 4000;
  std::vector<int> horizons = {84, 500, 2000};
};

struct EsnResult {
  std::vector<double> nrmse;  ///< one per horizon
  int valid_steps = 0;        ///< MG: valid prediction steps
  double aligned = 0;         ///< periodic: phase-aligned NRMSE of the last 200 steps
  bool stable = true;         ///< output stayed bounded over the longest horizon
};

/// The direx defaults of the ESN experiments for a pattern and size.
EsnParams DefaultEsnParams(const std::string& pattern, int size);

EsnResult RunEsn(const EsnParams& params, const std::string& pattern, const EsnProtocol& protocol,
                 std::uint64_t seed);

/// Protocol of the conceptor experiments: patterns loaded (batch), aperture
/// per pattern chosen on training data, continuation from the last driven
/// state scored against the pattern's true continuation.
struct ConceptorProtocol {
  EsnParams reservoir;
  LoadingParams loading;
  int train = 2000;
  int horizon = 84;
  std::string criterion = "validation";  ///< validation, norm, attenuation, fixed
  double fixed_aperture = 10.0;
  double min_aperture = 1.0, max_aperture = 1e5;
  int validation_horizon = 84;
};

/// Direx defaults: `all_in_one` selects the settings for loading all four
/// thesis patterns in one reservoir.
ConceptorProtocol DefaultConceptorProtocol(bool all_in_one);

struct ConceptorResult {
  std::vector<double> nrmse;      ///< continuation NRMSE per pattern
  std::vector<double> apertures;  ///< chosen aperture per pattern
};

/// Loads `patterns` into one reservoir (seeded) and scores each.
/// `network`, if given, receives the loaded network with the chosen apertures.
ConceptorResult RunConceptors(const ConceptorProtocol& protocol,
                              const std::vector<std::string>& patterns, std::uint64_t seed,
                              ConceptorNetwork* network = nullptr);

/// The same protocol on given patterns (D x T each, one D for all, T >=
/// washout + train + horizon). The reservoir's input size is D. `outputs`,
/// if given, receives each pattern's regenerated continuation (D x horizon).
ConceptorResult RunConceptorsOn(const ConceptorProtocol& protocol,
                                const std::vector<Eigen::MatrixXd>& patterns,
                                const std::vector<std::string>& names, std::uint64_t seed,
                                ConceptorNetwork* network = nullptr,
                                std::vector<Eigen::MatrixXd>* outputs = nullptr);

/// Jaeger's 4-pattern demo: phase-aligned NRMSE per pattern, at the fixed
/// aperture (criterion "fixed") or the selected one.
ConceptorResult RunJaegerDemo(std::uint64_t seed, const std::string& criterion,
                              double aperture = 10.0);

/// Morphing between the two demo sines: output period for each μ.
std::vector<double> RunMorph(std::uint64_t seed, const std::vector<double>& mus);

/// Incremental loading of Jaeger's 16-pattern set; NRMSE per pattern
/// (phase aligned), and the quota after each pattern.
struct IncrementalResult {
  std::vector<std::string> names;
  std::vector<double> nrmse;
  std::vector<double> quota;
};
/// `pattern_set`: "jaeger" (the values of his demo, each random pattern
/// min-max scaled to [-0.9, 0.9] as he does), "random" (seeded U(-1, 1)
/// values, scaled the same way) or "raw" (seeded U(-1, 1), unscaled: the set
/// direx used before). Throws on another name. Each pattern is driven for
/// loading.washout + 100 steps (Jaeger: washout 100).
IncrementalResult RunIncremental(std::uint64_t seed, double aperture, int size,
                                 const LoadingParams& loading, int count = 16,
                                 double input_scaling = 1.5,
                                 const std::string& pattern_set = "jaeger");

/// Progress on stderr: "\r<label> i/n".
void Progress(const std::string& label, int i, int n);

}  // namespace direx::learner::cli
