// Parameter sweeps of thesis figures 4.2-4.8, written as CSV and PNG.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace direx::learner::cli {

/// Sweeps `param` (spectral_radius, leak, size, ridge, aperture) for the
/// given patterns over `seeds` seeds from `first_seed`; writes
/// <out_dir>/sweep_<param>.csv and, if gnuplot is found, sweep_<param>.png.
/// ESN sweeps vary one parameter around the direx defaults of each pattern
/// and score generative NRMSE at horizon 84 and 500; the aperture sweep
/// loads each pattern alone with a fixed aperture and scores horizon 84.
void RunSweep(const std::string& param, const std::vector<std::string>& patterns, int seeds,
              std::uint64_t first_seed, const std::string& out_dir);

}  // namespace direx::learner::cli
