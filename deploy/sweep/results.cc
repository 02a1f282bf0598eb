#include "deploy/sweep/results.h"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <stdexcept>

#include "deploy/sweep/stats.h"
#include "services/runtime/seed.h"

namespace direx::sweep {
namespace {

void Flatten(const nlohmann::json& j, const std::string& prefix,
             std::vector<std::pair<std::string, std::string>>& out) {
  if (j.is_object()) {
    for (const auto& [key, value] : j.items()) {
      if (prefix.empty() && key == "seed") continue;
      if (value.is_array() && !value.empty() && value.front().is_object()) {
        for (size_t i = 0; i < value.size(); ++i) {
          nlohmann::json element = value[i];
          const bool by_robot = element.contains("robot") && element["robot"].is_number_unsigned();
          const std::string name = by_robot
                                       ? "robot" + std::to_string(element["robot"].get<uint64_t>())
                                       : key + "[" + std::to_string(i) + "]";
          if (by_robot) element.erase("robot");
          Flatten(element, prefix.empty() ? name : prefix + "." + name, out);
        }
        continue;
      }
      Flatten(value, prefix.empty() ? key : prefix + "." + key, out);
    }
    return;
  }
  if (j.is_number()) out.emplace_back(prefix, j.dump());
  if (j.is_null()) out.emplace_back(prefix, "");
}

std::string Number(double x) {
  if (!std::isfinite(x)) return "";
  char text[32];
  std::snprintf(text, sizeof text, "%.9g", x);
  return text;
}

std::ofstream OpenOrThrow(const std::string& path) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error("cannot write " + path);
  return out;
}

}  // namespace

const char* to_string(RunResult::Status status) {
  switch (status) {
    case RunResult::Status::kOk:
      return "ok";
    case RunResult::Status::kFailed:
      return "failed";
    case RunResult::Status::kPending:
      break;
  }
  return "pending";
}

std::vector<std::pair<std::string, std::string>> FlattenSummary(const nlohmann::json& summary) {
  std::vector<std::pair<std::string, std::string>> out;
  Flatten(summary, "", out);
  return out;
}

std::string CsvField(const std::string& text) {
  if (text.find_first_of(",\"\n\r") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

std::vector<std::string> MetricColumns(const std::vector<RunResult>& results) {
  std::vector<std::string> columns;
  std::set<std::string> seen;
  for (const RunResult& r : results) {
    for (const auto& [name, value] : r.numbers) {
      if (seen.insert(name).second) columns.push_back(name);
    }
  }
  return columns;
}

void WriteResultsCsv(const std::string& path, const SweepPlan& plan,
                     const std::vector<RunResult>& results) {
  const std::vector<std::string> metrics = MetricColumns(results);
  std::ofstream out = OpenOrThrow(path);
  out << "run,point";
  for (const std::string& p : plan.paths) out << "," << CsvField(p);
  out << ",seed,status,exit_code";
  for (const std::string& m : metrics) out << "," << CsvField(m);
  out << "\n";
  for (size_t i = 0; i < plan.runs.size(); ++i) {
    const SweepRun& run = plan.runs[i];
    const RunResult& r = results[i];
    out << run.hash << "," << run.point;
    for (const std::string& v : run.values) out << "," << CsvField(v);
    out << "," << run.seed << "," << to_string(r.status) << ",";
    if (r.status == RunResult::Status::kFailed) out << r.exit_code;
    std::map<std::string, std::string> by_name(r.numbers.begin(), r.numbers.end());
    for (const std::string& m : metrics) {
      const auto it = by_name.find(m);
      out << "," << (it == by_name.end() ? "" : it->second);
    }
    out << "\n";
  }
  if (!out.flush()) throw std::runtime_error("cannot write " + path);
}

std::vector<std::vector<std::string>> PointValues(const SweepPlan& plan) {
  std::vector<std::vector<std::string>> values(plan.points);
  for (const SweepRun& run : plan.runs) values[run.point] = run.values;
  return values;
}

std::vector<CellSummary> Summarise(const SweepPlan& plan, const std::vector<RunResult>& results,
                                   int resamples, uint64_t seed) {
  const std::vector<std::string> metrics = MetricColumns(results);
  // point -> metric -> numbers of its finished runs
  std::vector<std::map<std::string, std::vector<double>>> numbers(plan.points);
  std::vector<size_t> finished(plan.points, 0);
  for (size_t i = 0; i < plan.runs.size(); ++i) {
    if (results[i].status != RunResult::Status::kOk) continue;
    const size_t point = plan.runs[i].point;
    ++finished[point];
    for (const auto& [name, text] : results[i].numbers) {
      if (!text.empty()) numbers[point][name].push_back(std::stod(text));
    }
  }
  std::vector<CellSummary> cells;
  for (size_t p = 0; p < plan.points; ++p) {
    for (const std::string& m : metrics) {
      const std::vector<double>& x = numbers[p][m];
      CellSummary c;
      c.point = p;
      c.metric = m;
      c.runs = finished[p];
      c.n = x.size();
      c.median = Median(x);
      c.iqm = InterquartileMean(x);
      const uint64_t s = derive_seed(seed, "bootstrap:" + m, p);
      const Interval median = BootstrapInterval(x, Statistic::kMedian, resamples, s);
      const Interval iqm = BootstrapInterval(x, Statistic::kInterquartileMean, resamples, s);
      c.median_low = median.low;
      c.median_high = median.high;
      c.iqm_low = iqm.low;
      c.iqm_high = iqm.high;
      cells.push_back(c);
    }
  }
  return cells;
}

void WriteSummaryCsv(const std::string& path, const SweepPlan& plan,
                     const std::vector<std::vector<std::string>>& point_values,
                     const std::vector<CellSummary>& cells) {
  std::ofstream out = OpenOrThrow(path);
  out << "point";
  for (const std::string& p : plan.paths) out << "," << CsvField(p);
  out << ",metric,runs,n,median,iqm,median_low,median_high,iqm_low,iqm_high\n";
  for (const CellSummary& c : cells) {
    out << c.point;
    for (const std::string& v : point_values[c.point]) out << "," << CsvField(v);
    out << "," << CsvField(c.metric) << "," << c.runs << "," << c.n << "," << Number(c.median)
        << "," << Number(c.iqm) << "," << Number(c.median_low) << "," << Number(c.median_high)
        << "," << Number(c.iqm_low) << "," << Number(c.iqm_high) << "\n";
  }
  if (!out.flush()) throw std::runtime_error("cannot write " + path);
}

}  // namespace direx::sweep
