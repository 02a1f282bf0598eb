// Error measures for time-series regeneration (specs/conceptors.md, protocol 1–2).
#pragma once

#include <Eigen/Dense>

namespace direx::learner {

/// Standard NRMSE: RMSE divided by the standard deviation (population
/// variance) of the *target* over the evaluated window, per row, averaged
/// over rows. Rows are dimensions, columns time steps. A constant prediction
/// at the target mean scores 1. Throws on mismatched sizes or empty input.
double Nrmse(const Eigen::MatrixXd& target, const Eigen::MatrixXd& output);

/// Jaeger's nrmse.m form, kept only for comparison: RMSE over
/// sqrt(0.5 (var(y) + var(ŷ))) with n-1 variances.
double NrmseJaeger(const Eigen::MatrixXd& target, const Eigen::MatrixXd& output);

/// Result of phase alignment: the aligned NRMSE and the (fractional) shift
/// into the output at which the template fits best.
struct PhaseAlignment {
  double nrmse = 0.0;
  double shift = 0.0;
};

/// Phase-aligned NRMSE for periodic patterns (the spec's corrected
/// procedure): the output (1 x T) is interpolated by a natural cubic spline
/// `oversample` times finer; the template (1 x L, L >= 20 and >= 2 periods)
/// slides over it; the sub-sample shift that minimises the squared error at
/// the template's own sample times wins. The last output sample is never
/// used as a start. Standard NRMSE at that shift is returned.
PhaseAlignment PhaseAlignedNrmse(const Eigen::RowVectorXd& templ, const Eigen::RowVectorXd& output,
                                 int oversample = 20);

/// Valid prediction steps: the number of leading steps at which the
/// absolute error stays below `threshold` times the target's standard
/// deviation (per row; the minimum over rows).
int ValidSteps(const Eigen::MatrixXd& target, const Eigen::MatrixXd& output,
               double threshold = 0.4);

/// Mean period of a (roughly) periodic signal from its upward zero crossings
/// of the mean-removed signal, with linear interpolation. 0 if < 2 crossings.
double MeanPeriod(const Eigen::RowVectorXd& signal);

}  // namespace direx::learner
