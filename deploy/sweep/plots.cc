#include "deploy/sweep/plots.h"

#include <sys/wait.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "deploy/sweep/stats.h"
#include "monitor/plot_text.h"
#include "services/runtime/seed.h"

namespace direx::sweep {
namespace {

namespace fs = std::filesystem;

constexpr size_t kMaxLines = 8;

using monitor::GpQuote;
using monitor::Quote;
using monitor::Sanitize;

bool ParseNumber(const std::string& text, double* x) {
  if (text.empty()) return false;
  char* end = nullptr;
  *x = std::strtod(text.c_str(), &end);
  return end == text.c_str() + text.size() && std::isfinite(*x);
}

// How one axis maps its values to x.
struct AxisScale {
  bool numeric = true;
  bool log = false;
  std::vector<std::string> labels;  // distinct values in plan order
  double X(const std::string& value) const {
    double x = 0;
    if (numeric && ParseNumber(value, &x)) return x;
    return static_cast<double>(std::find(labels.begin(), labels.end(), value) - labels.begin());
  }
};

AxisScale ScaleOf(const SweepPlan& plan, size_t axis) {
  AxisScale s;
  double lo = INFINITY, hi = -INFINITY;
  for (const SweepRun& run : plan.runs) {
    const std::string& v = run.values[axis];
    if (std::find(s.labels.begin(), s.labels.end(), v) == s.labels.end()) s.labels.push_back(v);
    double x = 0;
    if (!ParseNumber(v, &x)) {
      s.numeric = false;
    } else {
      lo = std::min(lo, x);
      hi = std::max(hi, x);
    }
  }
  s.log = s.numeric && lo > 0 && hi / lo >= 100;
  return s;
}

// Metrics to draw: those asked for, else every one with two different values.
std::vector<std::string> MetricsToDraw(const std::vector<RunResult>& results,
                                       const std::vector<std::string>& asked) {
  std::vector<std::string> out;
  for (const std::string& m : MetricColumns(results)) {
    if (!asked.empty() && std::find(asked.begin(), asked.end(), m) == asked.end()) continue;
    std::set<std::string> distinct;
    for (const RunResult& r : results) {
      if (r.status != RunResult::Status::kOk) continue;
      for (const auto& [name, text] : r.numbers) {
        if (name == m && !text.empty()) distinct.insert(text);
      }
    }
    if (distinct.size() > 1) out.push_back(m);
  }
  return out;
}

std::string NumberOf(const RunResult& r, const std::string& metric) {
  for (const auto& [name, text] : r.numbers) {
    if (name == metric) return text;
  }
  return "";
}

}  // namespace

std::vector<std::string> WritePlots(const std::string& sweep_dir, const ExperimentSpec& spec,
                                    const SweepPlan& plan, const std::vector<RunResult>& results,
                                    const std::vector<CellSummary>& cells,
                                    const PlotOptions& options) {
  const fs::path dir = sweep_dir;
  fs::create_directories(dir / "plots");
  const bool random = spec.sweep().design() == SweepSpec::RANDOM;
  std::map<std::pair<size_t, std::string>, const CellSummary*> cell;
  for (const CellSummary& c : cells) cell[{c.point, c.metric}] = &c;
  const std::vector<std::vector<std::string>> point_values = PointValues(plan);

  std::ostringstream gp;
  std::vector<std::string> pngs;
  for (const std::string& metric : MetricsToDraw(results, options.metrics)) {
    for (size_t a = 0; a < plan.paths.size(); ++a) {
      const AxisScale scale = ScaleOf(plan, a);
      const std::string name = Sanitize(metric) + "__vs__" + Sanitize(plan.paths[a]);
      std::ofstream dat(dir / "plots" / (name + ".dat"));
      dat.precision(10);
      // Lines: (title, rows of x y low high), or for the random design one
      // line of points.
      std::vector<std::pair<std::string, std::vector<std::vector<double>>>> lines;
      if (random) {
        std::vector<std::vector<double>> rows;
        for (size_t i = 0; i < plan.runs.size(); ++i) {
          double y = 0;
          if (results[i].status == RunResult::Status::kOk &&
              ParseNumber(NumberOf(results[i], metric), &y)) {
            rows.push_back({scale.X(plan.runs[i].values[a]), y});
          }
        }
        lines.emplace_back("runs", rows);
      } else {
        // The other axes' values of each point name its line.
        std::map<std::string, std::vector<size_t>> by_rest;
        std::vector<std::string> order;
        for (size_t p = 0; p < plan.points; ++p) {
          std::string rest;
          for (size_t b = 0; b < plan.paths.size(); ++b) {
            if (b != a)
              rest += (rest.empty() ? "" : ", ") + plan.paths[b] + "=" + point_values[p][b];
          }
          if (by_rest.find(rest) == by_rest.end()) order.push_back(rest);
          by_rest[rest].push_back(p);
        }
        if (order.size() <= kMaxLines) {
          for (const std::string& rest : order) {
            std::vector<std::vector<double>> rows;
            for (size_t p : by_rest[rest]) {
              const auto it = cell.find({p, metric});
              if (it == cell.end() || it->second->n == 0) continue;
              const CellSummary& c = *it->second;
              rows.push_back({scale.X(point_values[p][a]), c.median, c.median_low, c.median_high});
            }
            lines.emplace_back(rest.empty() ? "median" : rest, rows);
          }
        } else {
          // Every run at a value of this axis, pooled over the other axes.
          std::vector<std::vector<double>> rows;
          for (const std::string& label : scale.labels) {
            std::vector<double> x;
            for (size_t i = 0; i < plan.runs.size(); ++i) {
              double y = 0;
              if (plan.runs[i].values[a] == label && results[i].status == RunResult::Status::kOk &&
                  ParseNumber(NumberOf(results[i], metric), &y)) {
                x.push_back(y);
              }
            }
            if (x.empty()) continue;
            const Interval ci = BootstrapInterval(x, Statistic::kMedian, options.resamples,
                                                  derive_seed(options.seed, "pooled:" + metric, a));
            rows.push_back({scale.X(label), Median(x), ci.low, ci.high});
          }
          lines.emplace_back("all runs at each value (median)", rows);
        }
      }
      size_t drawn = 0;
      std::string plot;
      for (size_t l = 0; l < lines.size(); ++l) {
        auto& rows = lines[l].second;
        if (rows.empty()) continue;
        std::sort(rows.begin(), rows.end());
        for (const auto& row : rows) {
          for (size_t k = 0; k < row.size(); ++k) dat << (k ? " " : "") << row[k];
          dat << "\n";
        }
        dat << "\n\n";
        const std::string src = "'plots/" + name + ".dat' index " + std::to_string(drawn);
        const std::string color = " lc " + std::to_string(l + 1);
        plot += plot.empty() ? "plot " : ", ";
        if (random) {
          plot += src + " using 1:2 with points pt 7 ps 0.6" + color + " title " +
                  GpQuote(lines[l].first);
        } else {
          plot += src + " using 1:3:4 with filledcurves" + color + " notitle, " + src +
                  " using 1:2:3:4 with yerrorlines" + color + " title " + GpQuote(lines[l].first);
        }
        ++drawn;
      }
      dat.close();
      if (drawn == 0) continue;
      gp << "set output 'plots/" << name << ".png'\n"
         << "set title "
         << GpQuote(metric + " vs " + plan.paths[a] +
                    (random ? " (each run)" : " (median, 95 % bootstrap interval)"))
         << "\n"
         << "set xlabel " << GpQuote(plan.paths[a]) << "\nset ylabel " << GpQuote(metric) << "\n"
         << (scale.log ? "set logscale x\n" : "unset logscale x\n");
      if (scale.numeric) {
        gp << "set xtics autofreq\nset offsets 0, 0, 0, 0\n";
      } else {
        gp << "set xtics (";
        for (size_t i = 0; i < scale.labels.size(); ++i)
          gp << (i ? ", " : "") << GpQuote(scale.labels[i]) << " " << i;
        gp << ")\nset offsets 0.5, 0.5, 0, 0\n";
      }
      gp << plot << "\n";
      pngs.push_back("plots/" + name + ".png");
    }
  }

  // report.md: what ran and every plot.
  size_t ok = 0, failed = 0;
  for (const RunResult& r : results) {
    ok += r.status == RunResult::Status::kOk ? 1 : 0;
    failed += r.status == RunResult::Status::kFailed ? 1 : 0;
  }
  std::ofstream md(dir / "report.md");
  md << "# Sweep " << spec.name() << "\n\n"
     << plan.runs.size() << " runs (" << plan.points << " points x seeds): " << ok << " finished, "
     << failed << " failed, " << plan.runs.size() - ok - failed << " not run. "
     << "One row per run in `results.csv`; per point and metric the median, the interquartile "
        "mean and their 95 % bootstrap intervals over the seeds in `summary.csv`.\n\n";
  for (const std::string& png : pngs) md << "![" << png << "](" << png << ")\n\n";
  md.close();
  if (pngs.empty()) return pngs;

  const fs::path script = dir / "plots" / "sweep.gp";
  std::ofstream(script) << "set terminal pngcairo size 900,520 noenhanced font 'Sans,10'\n"
                           "set grid\nset key outside right top\n"
                           "set style fill transparent solid 0.2 noborder\n"
                        << gp.str();
  const fs::path log = dir / "plots" / "sweep.log";
  const std::string command = "cd " + Quote(dir.string()) + " && " + Quote(options.gnuplot) +
                              " plots/sweep.gp >" + Quote(log.string()) + " 2>&1";
  const int status = std::system(command.c_str());
  if (status != 0) {
    std::ifstream in(log);
    std::stringstream err;
    err << in.rdbuf();
    throw std::runtime_error("gnuplot failed on " + script.string() + " (exit " +
                             std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) +
                             "): " + err.str());
  }
  return pngs;
}

}  // namespace direx::sweep
