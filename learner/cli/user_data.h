// direx-esn on users' own series (CSV or .npy files, learner/series_io.h):
// ESN prediction and generation, conceptor loading and regeneration, and
// regeneration from saved models. Each writes a report to `out` and returns
// the process exit code; bad files throw SeriesFileError (exit code 2 in
// main).
#pragma once

#include <Eigen/Dense>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "learner/cli/experiments.h"
#include "learner/esn.h"

namespace direx::learner::cli {

/// `direx-esn esn --input FILE`: without a target file, a one-step predictor
/// of the series is trained on its first washout + train samples and then
/// generates `test` steps in closed loop; with a target file (same length),
/// the network maps input to target, teacher forced, and is run on the test
/// part. NRMSE is against the true test part.
struct EsnFileOptions {
  std::string input, target;  ///< Series files (CSV or .npy).
  std::string output;         ///< Generated (or run) test outputs, if set.
  std::string save;           ///< Trained model file (direx.Model), if set.
  int train = -1;             ///< Training samples after washout; < 0: all but the test part.
  int test = -1;              ///< Test steps; < 0: a fifth of the series.
  /// Scale the input weights to the training part of the input series
  /// (ScaleInputsToSeries); direx-esn sets it unless --input-scaling is given.
  bool scale_inputs = false;
};
int EsnOnFiles(EsnParams params, const EsnFileOptions& options, std::ostream& out);

/// `direx-esn conceptor --patterns-file FILE ...`: each file holds one
/// pattern (all its columns), or, with dims_per_pattern = k > 0, one pattern
/// per k consecutive columns. All patterns are loaded into one reservoir (the
/// protocol's, seeded by `seed`), the aperture of each is chosen by the
/// protocol's criterion, and each is regenerated for protocol.horizon steps
/// from its last driven state and scored against its continuation.
struct ConceptorFileOptions {
  std::vector<std::string> files;
  int dims_per_pattern = 0;
  int train = -1;      ///< Driving samples after washout; < 0: all but the horizon.
  std::string output;  ///< Continuations, one column per pattern dimension, if set.
  std::string save;    ///< Loaded network file (direx.Model), if set.
};
int ConceptorsOnFiles(ConceptorProtocol protocol, const ConceptorFileOptions& options,
                      std::uint64_t seed, std::ostream& out);

/// Patterns of the files, with names (header names, or "<file>:<column>").
struct FilePatterns {
  std::vector<Eigen::MatrixXd> patterns;
  std::vector<std::string> names;
};
FilePatterns ReadPatternFiles(const std::vector<std::string>& files, int dims_per_pattern);

/// `direx-esn regenerate --model FILE`: a conceptor network regenerates a
/// primitive or a blend from x = 0.1; a plain ESN (a model without
/// primitives) either generates `steps` steps in closed loop after being
/// driven by the `warmup` series (its last sample is fed once, as after
/// training), or is run on the `input` series (and scored against `target`).
struct RegenerateOptions {
  std::string model;
  int primitive = 0;
  std::vector<double> blend;
  int steps = 200;
  std::string warmup, input, target, output;
};
int RegenerateFromModel(const RegenerateOptions& options, std::ostream& out);

}  // namespace direx::learner::cli
