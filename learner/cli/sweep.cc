#include "learner/cli/sweep.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <stdexcept>

#include "learner/cli/experiments.h"

namespace direx::learner::cli {
namespace {

std::vector<double> Values(const std::string& param) {
  if (param == "spectral_radius")
    return {0.2, 0.4, 0.6, 0.8, 0.9, 0.96, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5};
  if (param == "leak") return {0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0};
  if (param == "size") return {25, 50, 100, 200, 400};
  if (param == "ridge") return {1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2, 1};
  if (param == "aperture") {
    std::vector<double> v;
    for (int k = 0; k <= 20; ++k) v.push_back(std::pow(10.0, k / 4.0));
    return v;
  }
  throw std::invalid_argument("param: unknown '" + param +
                              "' (spectral_radius, leak, size, ridge, aperture)");
}

void Plot(const std::string& param, const std::vector<std::string>& patterns,
          const std::string& csv, const std::string& png, bool conceptor) {
  const std::string script = png + ".gp";
  std::ofstream gp(script);
  gp << "set terminal pngcairo noenhanced size 640,400 font ',10'\n"
     << "set output '" << png << "'\n"
     << "set datafile separator ','\n"
     << "set logscale y\nset format y '%.0e'\n"
     << "set key outside right\n"
     << "set xlabel '" << param << "'\n"
     << "set ylabel 'NRMSE h" << (conceptor ? "84" : "500") << " (median, min..max)'\n"
     << "set title '" << (conceptor ? "conceptor, pattern alone" : "ESN, generative") << ": "
     << param << "'\n";
  if (param == "ridge" || param == "aperture" || param == "size")
    gp << "set logscale x\nset format x '%.0e'\n";
  if (param == "size") gp << "set format x '%g'\n";
  gp << "plot ";
  // Columns: pattern,value,median84,min84,max84,median500,min500,max500
  const int col = conceptor ? 3 : 6;
  for (size_t j = 0; j < patterns.size(); ++j) {
    gp << (j ? ", " : "") << "'" << csv << "' using ($1==" << j << "?$2:1/0):" << col << ":"
       << col + 1 << ":" << col + 2 << " with yerrorlines title '" << patterns[j] << "'";
  }
  gp << "\n";
  gp.close();
  const std::string cmd = "gnuplot '" + script + "' 2>/dev/null";
  if (std::system(cmd.c_str()) != 0) std::cerr << "gnuplot failed; CSV written to " << csv << "\n";
  std::remove(script.c_str());
}

}  // namespace

void RunSweep(const std::string& param, const std::vector<std::string>& patterns, int seeds,
              std::uint64_t first_seed, const std::string& out_dir) {
  const std::vector<double> values = Values(param);
  const bool conceptor = param == "aperture";
  const std::string csv = out_dir + "/sweep_" + param + ".csv";
  std::ofstream out(csv);
  if (!out) throw std::runtime_error("cannot write " + csv);
  out << "# pattern index,value,median_h84,min_h84,max_h84,median_h500,min_h500,max_h500; "
         "patterns:";
  for (const auto& p : patterns) out << " " << p;
  out << "\n";
  const int total = static_cast<int>(patterns.size() * values.size());
  int done = 0;
  for (size_t j = 0; j < patterns.size(); ++j) {
    for (double v : values) {
      Progress("sweep " + param, done++, total);
      std::vector<double> e84, e500;
      for (int s = 0; s < seeds; ++s) {
        const std::uint64_t seed = first_seed + static_cast<std::uint64_t>(s);
        try {
          if (conceptor) {
            ConceptorProtocol proto = DefaultConceptorProtocol(false);
            proto.criterion = "fixed";
            proto.fixed_aperture = v;
            e84.push_back(RunConceptors(proto, {patterns[j]}, seed + 1000 * j).nrmse[0]);
            e500.push_back(e84.back());
          } else {
            EsnParams p =
                DefaultEsnParams(patterns[j], param == "size" ? static_cast<int>(v) : 100);
            if (param == "spectral_radius") p.spectral_radius = v;
            if (param == "leak") p.leak_rate = v;
            if (param == "ridge") p.ridge = v;
            EsnProtocol proto;
            proto.horizons = {84, 500};
            const EsnResult r = RunEsn(p, patterns[j], proto, seed);
            e84.push_back(r.nrmse[0]);
            e500.push_back(r.nrmse[1]);
          }
        } catch (const std::exception&) {
          // A failed fit (e.g. a singular ridge system) counts as diverged.
          e84.push_back(INFINITY);
          e500.push_back(INFINITY);
        }
      }
      // Diverged runs are clipped at 10 so that the plot stays readable.
      for (auto* e : {&e84, &e500})
        for (double& x : *e) x = std::isfinite(x) ? std::min(x, 10.0) : 10.0;
      const Stats a = Summarise(e84), b = Summarise(e500);
      out << j << "," << v << "," << a.median << "," << a.min << "," << a.max << "," << b.median
          << "," << b.min << "," << b.max << "\n";
    }
  }
  Progress("sweep " + param, total, total);
  out.close();
  Plot(param, patterns, csv, out_dir + "/sweep_" + param + ".png", conceptor);
  std::cout << "wrote " << csv << " and " << out_dir << "/sweep_" << param << ".png\n";
}

}  // namespace direx::learner::cli
