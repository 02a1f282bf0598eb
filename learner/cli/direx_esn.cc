// direx-esn: reproduces the thesis' ESN and conceptor time-series
// experiments (chapter 4.2), Jaeger's demos, and the parameter sweeps.
// Every result is the median and min..max over seeds first_seed ...
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "learner/cli/experiments.h"
#include "learner/cli/sweep.h"
#include "learner/cli/user_data.h"
#include "learner/model_io.h"
#include "services/runtime/describe.h"

namespace dl = direx::learner;
namespace dc = direx::learner::cli;

namespace {

struct Common {
  int seeds = 10;
  std::uint64_t first_seed = 1;
};

std::string Fmt(double v) {
  char buf[64];
  if (!std::isfinite(v)) return "inf";
  std::snprintf(buf, sizeof buf, (std::abs(v) < 1e-3 && v != 0) ? "%.2e" : "%.4f", v);
  return buf;
}

std::string FmtStats(const dc::Stats& s) {
  return Fmt(s.median) + " [" + Fmt(s.min) + ".." + Fmt(s.max) + "]";
}

std::vector<std::string> Split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  return out;
}

// ESN overrides shared by the esn and sweep subcommands.
struct EsnOverrides {
  double leak = -1, rho = -1, ridge = -1, input_scaling = -1, bias_scaling = -1, density = -1;
  int washout = -1;
  int readout_input = -1;
  void Apply(dl::EsnParams& p) const {
    if (leak > 0) p.leak_rate = leak;
    if (rho >= 0) p.spectral_radius = rho;
    if (ridge >= 0) p.ridge = ridge;
    if (input_scaling >= 0) p.input_scaling = input_scaling;
    if (bias_scaling >= 0) p.bias_scaling = bias_scaling;
    if (density > 0) p.density = density;
    if (washout >= 0) p.washout = washout;
    if (readout_input >= 0) p.readout_uses_input = readout_input != 0;
  }
  void Add(CLI::App* app) {
    app->add_option("--leak", leak, "leak rate a in (0, 1]");
    app->add_option("--rho", rho, "spectral radius");
    app->add_option("--ridge", ridge, "ridge beta (raw X X^T)");
    app->add_option("--input-scaling", input_scaling, "input scaling");
    app->add_option("--bias-scaling", bias_scaling, "bias scaling");
    app->add_option("--density", density, "recurrent density (1 = dense)");
    app->add_option("--washout", washout, "washout steps");
    app->add_option("--readout-input", readout_input, "1: readout on [1;u;x], 0: on [1;x]");
  }
};

struct EsnSummary {
  std::vector<dc::Stats> nrmse;
  dc::Stats valid, aligned;
  int unstable = 0;
};

EsnSummary RunEsnSeeds(const dl::EsnParams& p, const std::string& pattern,
                       const dc::EsnProtocol& protocol, const Common& c, const std::string& label) {
  std::vector<std::vector<double>> per(protocol.horizons.size());
  std::vector<double> valid, aligned;
  EsnSummary s;
  for (int i = 0; i < c.seeds; ++i) {
    dc::Progress(label, i, c.seeds);
    const dc::EsnResult r =
        dc::RunEsn(p, pattern, protocol, c.first_seed + static_cast<std::uint64_t>(i));
    for (size_t h = 0; h < per.size(); ++h) per[h].push_back(r.nrmse[h]);
    valid.push_back(r.valid_steps);
    aligned.push_back(r.aligned);
    if (!r.stable) ++s.unstable;
  }
  dc::Progress(label, c.seeds, c.seeds);
  for (auto& v : per) s.nrmse.push_back(dc::Summarise(v));
  s.valid = dc::Summarise(valid);
  s.aligned = dc::Summarise(aligned);
  return s;
}

struct ConceptorSummary {
  std::vector<dc::Stats> nrmse, aperture;
};

ConceptorSummary RunConceptorSeeds(const dc::ConceptorProtocol& proto,
                                   const std::vector<std::string>& names, bool one_reservoir,
                                   const Common& c, const std::string& label) {
  std::vector<std::vector<double>> e(names.size()), a(names.size());
  for (int i = 0; i < c.seeds; ++i) {
    dc::Progress(label, i, c.seeds);
    const std::uint64_t seed = c.first_seed + static_cast<std::uint64_t>(i);
    if (one_reservoir) {
      const auto r = dc::RunConceptors(proto, names, seed);
      for (size_t j = 0; j < names.size(); ++j) {
        e[j].push_back(r.nrmse[j]);
        a[j].push_back(r.apertures[j]);
      }
    } else {
      for (size_t j = 0; j < names.size(); ++j) {
        const auto r = dc::RunConceptors(proto, {names[j]}, seed + 1000 * j);
        e[j].push_back(r.nrmse[0]);
        a[j].push_back(r.apertures[0]);
      }
    }
  }
  dc::Progress(label, c.seeds, c.seeds);
  ConceptorSummary s;
  for (size_t j = 0; j < names.size(); ++j) {
    s.nrmse.push_back(dc::Summarise(e[j]));
    s.aperture.push_back(dc::Summarise(a[j]));
  }
  return s;
}

const char* Pass(bool ok) { return ok ? "yes" : "**no**"; }

int CmdTable(const Common& c) {
  std::cout << "| case | thesis | direx, median [min..max] over " << c.seeds
            << " seeds | target | met |\n"
            << "|---|---|---|---|---|\n";
  dc::EsnProtocol proto;
  {
    const auto s = RunEsnSeeds(dc::DefaultEsnParams("mg", 100), "mg", proto, c, "ESN MG N=100");
    std::cout << "| ESN MG N=100, h84 | 0.4557 (form unclear) | " << FmtStats(s.nrmse[0])
              << " | <= 0.05 | " << Pass(s.nrmse[0].median <= 0.05) << " |\n";
    std::cout << "| ESN MG N=100, h500 | | " << FmtStats(s.nrmse[1]) << " | <= 0.40 | "
              << Pass(s.nrmse[1].median <= 0.40) << " |\n";
    std::cout << "| ESN MG N=100, h2000 | | " << FmtStats(s.nrmse[2]) << " | | |\n";
    std::cout << "| ESN MG N=100, valid steps | | " << FmtStats(s.valid) << " | | |\n";
  }
  {
    const auto s = RunEsnSeeds(dc::DefaultEsnParams("mg", 1000), "mg", proto, c, "ESN MG N=1000");
    std::cout << "| ESN MG N=1000, h84 | - | " << FmtStats(s.nrmse[0]) << " | <= 0.002 | "
              << Pass(s.nrmse[0].median <= 0.002) << " |\n";
    std::cout << "| ESN MG N=1000, h500 | | " << FmtStats(s.nrmse[1]) << " | | |\n";
    std::cout << "| ESN MG N=1000, valid steps | | " << FmtStats(s.valid) << " | | |\n";
  }
  {
    const auto s = RunEsnSeeds(dc::DefaultEsnParams("sum", 100), "sum", proto, c, "ESN sum");
    std::cout << "| ESN sum (0.5 HF + MG) N=100, h84 / h500 | 0.3787 (horizon unclear) | "
              << FmtStats(s.nrmse[0]) << " / " << FmtStats(s.nrmse[1]) << " | - | |\n";
  }
  for (const std::string pat : {"lf", "hf"}) {
    const auto s = RunEsnSeeds(dc::DefaultEsnParams(pat, 100), pat, proto, c, "ESN " + pat);
    const double thesis = pat == "lf" ? 0.0157 : 0.0021;
    std::cout << "| ESN " << pat << " sine N=100, h500 | " << thesis << " | "
              << FmtStats(s.nrmse[1]) << ", unstable seeds " << s.unstable
              << " | <= 1e-5, all stable | " << Pass(s.nrmse[1].median <= 1e-5 && s.unstable == 0)
              << " |\n";
    std::cout << "| ESN " << pat << " sine N=100, h2000 | | " << FmtStats(s.nrmse[2]) << " | | |\n";
  }
  {
    const std::vector<std::string> names = {"mg", "lf", "hf", "sum"};
    const std::vector<double> thesis = {0.7254, 0.6093, 0.0059, 0.4656},
                              target = {0.3, 0.01, 1e-4, 0.3};
    const auto s =
        RunConceptorSeeds(dc::DefaultConceptorProtocol(false), names, false, c, "conceptor alone");
    for (size_t j = 0; j < names.size(); ++j)
      std::cout << "| conceptor alone " << names[j] << ", h84 | " << thesis[j] << " | "
                << FmtStats(s.nrmse[j]) << " (α " << Fmt(s.aperture[j].median)
                << ") | <= " << target[j] << " | " << Pass(s.nrmse[j].median <= target[j])
                << " |\n";
  }
  {
    const std::vector<std::string> names = {"mg", "lf", "hf", "sum"};
    const std::vector<double> thesis = {1.5569, 1.2578, 0.0770, 0.5451},
                              target = {1.0, 0.5, 0.01, 0.5};
    const auto s =
        RunConceptorSeeds(dc::DefaultConceptorProtocol(true), names, true, c, "four in one");
    for (size_t j = 0; j < names.size(); ++j)
      std::cout << "| four in one reservoir " << names[j] << ", h84 | " << thesis[j] << " | "
                << FmtStats(s.nrmse[j]) << " (α " << Fmt(s.aperture[j].median)
                << ") | <= " << target[j] << " | " << Pass(s.nrmse[j].median <= target[j])
                << " |\n";
  }
  for (const std::string crit : {"fixed", "validation"}) {
    std::vector<std::vector<double>> e(4);
    for (int i = 0; i < c.seeds; ++i) {
      dc::Progress("Jaeger demo " + crit, i, c.seeds);
      const auto r = dc::RunJaegerDemo(c.first_seed + static_cast<std::uint64_t>(i), crit);
      for (int j = 0; j < 4; ++j)
        e[static_cast<size_t>(j)].push_back(r.nrmse[static_cast<size_t>(j)]);
    }
    dc::Progress("Jaeger demo", c.seeds, c.seeds);
    const double target = crit == "fixed" ? 0.01 : 0.003;
    const char* names[] = {"sine1", "sine2", "p5", "p5noisy"};
    for (size_t j = 0; j < 4; ++j) {
      const auto s = dc::Summarise(e[j]);
      std::cout << "| Jaeger demo " << names[j]
                << (crit == "fixed" ? ", α = 10" : ", α by validation") << ", phase aligned | - | "
                << FmtStats(s) << " | <= " << target << " | " << Pass(s.median <= target) << " |\n";
    }
  }
  {
    const std::vector<double> mus = {0.0, 0.25, 0.5, 0.75, 1.0};
    int monotone = 0;
    std::string example;
    for (int i = 0; i < c.seeds; ++i) {
      const auto periods = dc::RunMorph(c.first_seed + static_cast<std::uint64_t>(i), mus);
      bool ok = true;
      for (size_t k = 1; k < periods.size(); ++k) ok = ok && periods[k] > periods[k - 1];
      monotone += ok;
      if (i == 0)
        for (double p : periods) example += Fmt(p) + " ";
    }
    std::cout << "| morph sine1 -> sine2, period at μ = 0, .25, .5, .75, 1 | - | seed 1: "
              << example << "; strictly monotone in " << monotone << "/" << c.seeds
              << " seeds | strictly monotone | " << Pass(monotone == c.seeds) << " |\n";
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "direx-esn: ESN and conceptor experiments of the direx thesis reproduction (chapter 4.2).\n"
      "Results are the median [min..max] over --seeds seeds; standard NRMSE = RMSE / std(target)."};
  // --describe stands alone: every direx binary answers it (no topics here).
  for (int i = 1; i < argc; ++i) {
    if (std::string(argv[i]) == "--describe") {
      std::cout << direx::describe_json("direx-esn") << std::endl;
      return 0;
    }
  }
  app.require_subcommand(1);
  Common c;
  app.add_option("--seeds", c.seeds, "number of seeds (default 10)")->check(CLI::PositiveNumber);
  app.add_option("--first-seed", c.first_seed, "first seed (default 1)");

  // table
  auto* table =
      app.add_subcommand("table", "all must-show rows beside the thesis' numbers (markdown)");

  // esn
  auto* esn = app.add_subcommand("esn", "ESN alone: generative NRMSE at horizons 84, 500, 2000");
  std::string pattern = "mg";
  int size = 100, train = 4000;
  EsnOverrides ov;
  esn->add_option("--pattern", pattern, "mg, lf, hf, sum, sine1, sine2, p5, p5noisy");
  esn->add_option("--size", size, "reservoir size N");
  esn->add_option("--train", train,
                  "training samples after washout (with --input: default all but --test)");
  ov.Add(esn);
  dc::EsnFileOptions e_files;
  esn->add_option("--input", e_files.input,
                  "your series: CSV (one column per dimension, optional header) or .npy (T, D); "
                  "replaces --pattern, uses --first-seed only and the defaults for users' "
                  "series (UserEsnParams in learner/esn.h: leak 0.3, rho 0.9, input scaling 0.2 "
                  "per std, bias 0.2, ridge 1e-5, washout 100, "
                  "readout on [1;x], with --target on [1;u;x], input weights scaled to the series) "
                  "unless overridden; "
                  "--input-scaling turns the scaling to the series off");
  esn->add_option("--target", e_files.target,
                  "with --input: target series of the same length (input -> target mapping, "
                  "teacher forced); without it the ESN predicts --input and generates");
  esn->add_option("--test", e_files.test, "with --input: test steps (default a fifth)");
  esn->add_option("--output", e_files.output,
                  "with --input: write the test outputs (.csv or .npy)");
  esn->add_option("--save", e_files.save, "with --input: save the trained ESN (direx.Model)");

  // conceptor
  auto* con =
      app.add_subcommand("conceptor", "conceptors: each pattern alone, or all in one reservoir");
  std::string patterns = "mg,lf,hf,sum", criterion = "validation";
  bool one = false;
  double c_rho = -1, c_in = -1, c_bias = -1, c_leak = -1, c_rw = -1, c_ro = -1, c_alpha = 10;
  int c_size = -1, c_vh = -1, c_h = 84;
  con->add_option("--patterns", patterns, "comma-separated pattern names");
  con->add_flag("--one-reservoir", one, "load all patterns into one reservoir");
  con->add_option("--criterion", criterion,
                  "aperture: validation (default), norm, attenuation, fixed");
  con->add_option("--aperture", c_alpha, "aperture for --criterion fixed");
  con->add_option("--rho", c_rho, "spectral radius");
  con->add_option("--input-scaling", c_in, "input scaling");
  con->add_option("--bias-scaling", c_bias, "bias scaling");
  con->add_option("--leak", c_leak, "leak rate");
  con->add_option("--ridge-w", c_rw, "loading ridge (raw)");
  con->add_option("--ridge-out", c_ro, "readout ridge (raw)");
  con->add_option("--size", c_size, "reservoir size");
  con->add_option("--validation-horizon", c_vh, "closed-loop validation horizon");
  con->add_option("--horizon", c_h, "test horizon (84, 500, 2000, ...)");
  dc::ConceptorFileOptions c_files;
  int c_washout = -1;
  con->add_option("--patterns-file", c_files.files,
                  "your patterns: CSV or .npy files, one pattern per file (all its columns) or "
                  "per --dims-per-pattern columns; repeatable; replaces --patterns, loads all into "
                  "one reservoir of seed --first-seed");
  con->add_option("--dims-per-pattern", c_files.dims_per_pattern,
                  "with --patterns-file: columns per pattern (default: all of a file)");
  con->add_option("--washout", c_washout, "washout steps (default 500)");
  con->add_option(
      "--train", c_files.train,
      "with --patterns-file: driving samples after washout (default all but --horizon)");
  con->add_option("--output", c_files.output,
                  "with --patterns-file: write each pattern's regenerated continuation");
  std::string c_save;
  con->add_option("--save", c_save,
                  "save the network of --first-seed (all patterns in one reservoir) to this file");

  // regenerate
  auto* regen = app.add_subcommand(
      "regenerate", "load a saved model and regenerate a primitive or a blend (CSV)");
  std::string r_weights;
  dc::RegenerateOptions regen_opts;
  regen->add_option("--model", regen_opts.model, "model file (direx.Model, binary protobuf)")
      ->required();
  regen->add_option("--primitive", regen_opts.primitive, "primitive index");
  regen->add_option("--blend", r_weights,
                    "comma-separated convex weights, one per primitive (overrides --primitive)");
  regen->add_option("--steps", regen_opts.steps, "steps to regenerate");
  regen->add_option(
      "--warmup", regen_opts.warmup,
      "plain ESN: series to drive it with before generating (e.g. its training part)");
  regen->add_option("--input", regen_opts.input, "plain ESN: run it on this input series instead");
  regen->add_option("--target", regen_opts.target,
                    "with --input: score the outputs against this series");
  regen->add_option("--output", regen_opts.output,
                    "write the outputs (.csv or .npy) instead of stdout");

  // jaeger
  auto* jd = app.add_subcommand("jaeger", "Jaeger's 4-pattern demo, phase-aligned NRMSE");
  std::string j_crit = "fixed";
  double j_alpha = 10;
  jd->add_option("--criterion", j_crit, "fixed (default, α = 10), validation, norm, attenuation");
  jd->add_option("--aperture", j_alpha, "aperture for fixed");

  // morph
  auto* morph = app.add_subcommand("morph", "morphing between the demo sines: output period per μ");

  // incremental
  auto* inc = app.add_subcommand("incremental", "incremental loading of 16 patterns (spec 2.8)");
  double i_alpha = 1000;
  int i_size = 100;
  inc->add_option("--aperture", i_alpha, "aperture");
  inc->add_option("--size", i_size, "reservoir size");
  int i_count = 16;
  dl::LoadingParams i_loading;
  i_loading.ridge_out = 0.01;
  i_loading.washout = 100;
  inc->add_option("--washout", i_loading.washout, "washout per pattern (Jaeger: 100)");
  inc->add_option("--count", i_count, "number of patterns (<= 16)");
  double i_input = 1.5;
  inc->add_option("--input-scaling", i_input, "input scaling (Jaeger: 1.5)");
  inc->add_option("--ridge-d", i_loading.ridge_D, "ridge of the D update (<= 0: aperture^-2)");
  inc->add_option("--ridge-out", i_loading.ridge_out, "readout ridge (on X X^T / L)");
  inc->add_option("--free-space-threshold", i_loading.free_space_threshold,
                  "F projects onto eig(A) < this (<= 0: Jaeger's F = I - A)");
  std::string i_patterns = "jaeger";
  inc->add_option("--patterns", i_patterns,
                  "jaeger (his values), random (seeded, scaled as his), raw (seeded, unscaled)");
  bool i_per_seed = false;
  inc->add_flag("--per-seed", i_per_seed, "also print each seed's NRMSE per pattern");

  // sweep
  auto* sweep =
      app.add_subcommand("sweep", "parameter sweep (thesis figures 4.2-4.8) to CSV and PNG");
  std::string s_param = "spectral_radius", s_patterns = "mg,lf,hf,sum", s_out = ".";
  sweep->add_option("--param", s_param, "spectral_radius, leak, size, ridge, aperture")->required();
  sweep->add_option("--patterns", s_patterns, "comma-separated pattern names");
  sweep->add_option("--out", s_out, "output directory");

  CLI11_PARSE(app, argc, argv);
  try {
    if (table->parsed()) return CmdTable(c);
    if (sweep->parsed()) {
      dc::RunSweep(s_param, Split(s_patterns), c.seeds, c.first_seed, s_out);
      return 0;
    }
    if (esn->parsed() && !e_files.input.empty()) {
      dl::EsnParams p = dl::UserEsnParams(e_files.target.empty());
      if (esn->count("--size")) p.reservoir_size = size;
      p.seed = c.first_seed;
      ov.Apply(p);
      e_files.scale_inputs = ov.input_scaling < 0;
      if (esn->count("--train")) e_files.train = train;
      return dc::EsnOnFiles(p, e_files, std::cout);
    }
    if (esn->parsed()) {
      dl::EsnParams p = dc::DefaultEsnParams(pattern, size);
      ov.Apply(p);
      dc::EsnProtocol proto;
      proto.train = train;
      const auto s = RunEsnSeeds(p, pattern, proto, c, "esn");
      std::cout << "pattern " << pattern << " N=" << size << " leak=" << p.leak_rate
                << " rho=" << p.spectral_radius << " ridge=" << p.ridge << " in=" << p.input_scaling
                << " bias=" << p.bias_scaling << " density=" << p.density
                << " washout=" << p.washout << " train=" << train << "\n";
      for (size_t h = 0; h < proto.horizons.size(); ++h)
        std::cout << "  NRMSE h" << proto.horizons[h] << ": " << FmtStats(s.nrmse[h]) << "\n";
      std::cout << "  valid steps: " << FmtStats(s.valid) << "\n";
      if (dc::IsPeriodic(pattern))
        std::cout << "  phase-aligned (last 200): " << FmtStats(s.aligned) << "\n";
      std::cout << "  unstable seeds: " << s.unstable << "/" << c.seeds << "\n";
      return 0;
    }
    if (con->parsed()) {
      dc::ConceptorProtocol proto = dc::DefaultConceptorProtocol(one);
      if (c_rho >= 0) proto.reservoir.spectral_radius = c_rho;
      if (c_in >= 0) proto.reservoir.input_scaling = c_in;
      if (c_bias >= 0) proto.reservoir.bias_scaling = c_bias;
      if (c_leak > 0) proto.reservoir.leak_rate = c_leak;
      if (c_rw >= 0) proto.loading.ridge_W = c_rw;
      if (c_ro >= 0) proto.loading.ridge_out = c_ro;
      if (c_size > 0) proto.reservoir.reservoir_size = c_size;
      if (c_vh > 0) proto.validation_horizon = c_vh;
      proto.criterion = criterion;
      proto.horizon = c_h;
      proto.fixed_aperture = c_alpha;
      if (c_washout >= 0) proto.loading.washout = c_washout;
      if (!c_files.files.empty()) {
        c_files.save = c_save;
        return dc::ConceptorsOnFiles(proto, c_files, c.first_seed, std::cout);
      }
      const auto names = Split(patterns);
      if (!c_save.empty()) {
        dl::ConceptorNetwork net;
        dc::RunConceptors(proto, names, c.first_seed, &net);
        direx::Model model;
        dl::ToProto(net, &model);
        model.set_version(1);
        model.set_created_by("direx-esn conceptor");
        dl::SaveModel(model, c_save);
        std::cout << "saved " << names.size() << " primitives to " << c_save << "\n";
      }
      const auto s = RunConceptorSeeds(proto, names, one, c, "conceptor");
      for (size_t j = 0; j < names.size(); ++j)
        std::cout << names[j] << ": NRMSE h" << proto.horizon << " " << FmtStats(s.nrmse[j])
                  << "  aperture " << FmtStats(s.aperture[j]) << "\n";
      return 0;
    }
    if (jd->parsed()) {
      std::vector<std::vector<double>> e(4), a(4);
      for (int i = 0; i < c.seeds; ++i) {
        dc::Progress("jaeger", i, c.seeds);
        const auto r =
            dc::RunJaegerDemo(c.first_seed + static_cast<std::uint64_t>(i), j_crit, j_alpha);
        for (size_t j = 0; j < 4; ++j) {
          e[j].push_back(r.nrmse[j]);
          a[j].push_back(r.apertures[j]);
        }
      }
      dc::Progress("jaeger", c.seeds, c.seeds);
      const char* names[] = {"sine1", "sine2", "p5", "p5noisy"};
      for (size_t j = 0; j < 4; ++j)
        std::cout << names[j] << ": aligned NRMSE " << FmtStats(dc::Summarise(e[j]))
                  << "  aperture " << FmtStats(dc::Summarise(a[j])) << "\n";
      return 0;
    }
    if (regen->parsed()) {
      for (const auto& w : Split(r_weights)) regen_opts.blend.push_back(std::stod(w));
      return dc::RegenerateFromModel(regen_opts, std::cout);
    }
    if (morph->parsed()) {
      const std::vector<double> mus = {0.0, 0.25, 0.5, 0.75, 1.0};
      for (int i = 0; i < c.seeds; ++i) {
        const auto p = dc::RunMorph(c.first_seed + static_cast<std::uint64_t>(i), mus);
        std::cout << "seed " << c.first_seed + static_cast<std::uint64_t>(i) << ":";
        for (double v : p) std::cout << " " << Fmt(v);
        std::cout << "\n";
      }
      return 0;
    }
    if (inc->parsed()) {
      const size_t count = static_cast<size_t>(i_count);
      std::vector<std::vector<double>> e(count), q(count);
      std::vector<std::string> names;
      for (int i = 0; i < c.seeds; ++i) {
        dc::Progress("incremental", i, c.seeds);
        const auto r = dc::RunIncremental(c.first_seed + static_cast<std::uint64_t>(i), i_alpha,
                                          i_size, i_loading, i_count, i_input, i_patterns);
        names = r.names;
        for (size_t j = 0; j < count; ++j) {
          e[j].push_back(r.nrmse[j]);
          q[j].push_back(r.quota[j]);
        }
      }
      dc::Progress("incremental", c.seeds, c.seeds);
      for (size_t j = 0; j < count; ++j)
        std::cout << j + 1 << " " << names[j] << ": aligned NRMSE " << FmtStats(dc::Summarise(e[j]))
                  << "  quota " << Fmt(dc::Summarise(q[j]).median) << "\n";
      if (i_per_seed) {
        std::cout << "per seed (from seed " << c.first_seed << "):\n";
        for (size_t j = 0; j < count; ++j) {
          std::cout << j + 1 << " " << names[j] << ":";
          for (double v : e[j]) std::cout << " " << Fmt(v);
          std::cout << "\n";
        }
      }
      return 0;
    }
  } catch (const std::exception& e) {
    std::cerr << "direx-esn: " << e.what() << "\n";
    return 2;
  }
  return 0;
}
