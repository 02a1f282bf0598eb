#include "deploy/sweep/design.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include <cctype>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <set>

#include "services/runtime/spec.h"

namespace direx::sweep {
namespace {

using google::protobuf::Descriptor;
using google::protobuf::FieldDescriptor;
using google::protobuf::TextFormat;

constexpr size_t kMaxRuns = 100000;

class Silent : public google::protobuf::io::ErrorCollector {
 public:
  void AddError(int, google::protobuf::io::ColumnNumber, const std::string&) override {}
};

std::string Key(const std::string& field, int axis, const std::string& axis_field) {
  return field + "|" + std::to_string(axis) + "|" + axis_field;
}

// The place of a field's first value in a parse tree, "line:column" (1-based).
std::string PlaceOf(const TextFormat::ParseInfoTree* tree, const FieldDescriptor* field) {
  const auto at = tree->GetLocation(field, field->is_repeated() ? 0 : -1);
  if (at.line < 0) return "";
  return std::to_string(at.line + 1) + ":" + std::to_string(at.column + 1);
}

// The first path segment: "controller" of "controller.eps_c", "robots" of "robots[0].kind".
std::string Head(const std::string& path) { return path.substr(0, path.find_first_of(".[")); }

std::string FormatDouble(double x) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", x);
  return text;
}

// A uniform double in [0, 1) from 53 bits: the same on every platform, unlike
// std::uniform_real_distribution.
double Uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1p-53; }

}  // namespace

SweepLocations::SweepLocations(const std::string& file, const std::string& text) : file_(file) {
  ExperimentSpec parsed;
  TextFormat::ParseInfoTree tree;
  TextFormat::Parser parser;
  Silent silent;
  parser.RecordErrorsTo(&silent);
  parser.WriteLocationsTo(&tree);
  parser.ParseFromString(text, &parsed);
  const FieldDescriptor* sweep_field = ExperimentSpec::descriptor()->FindFieldByName("sweep");
  const auto* sweep = tree.GetTreeForNested(sweep_field, -1);
  if (sweep == nullptr) return;
  const Descriptor* d = SweepSpec::descriptor();
  places_.emplace_back(Key("", -1, ""), PlaceOf(&tree, sweep_field));
  for (int i = 0; i < d->field_count(); ++i) {
    places_.emplace_back(Key(d->field(i)->name(), -1, ""), PlaceOf(sweep, d->field(i)));
  }
  const FieldDescriptor* axes = d->FindFieldByName("axes");
  for (int a = 0; a < parsed.sweep().axes_size(); ++a) {
    const auto* axis = sweep->GetTreeForNested(axes, a);
    if (axis == nullptr) continue;
    const auto at = sweep->GetLocation(axes, a);
    if (at.line >= 0) {
      places_.emplace_back(Key("axes", a, ""),
                           std::to_string(at.line + 1) + ":" + std::to_string(at.column + 1));
    }
    const Descriptor* ad = SweepSpec::Axis::descriptor();
    for (int i = 0; i < ad->field_count(); ++i) {
      places_.emplace_back(Key("axes", a, ad->field(i)->name()), PlaceOf(axis, ad->field(i)));
    }
    const FieldDescriptor* values = ad->FindFieldByName("values");
    for (int v = 0; v < parsed.sweep().axes(a).values_size(); ++v) {
      const auto value_at = axis->GetLocation(values, v);
      if (value_at.line < 0) continue;
      places_.emplace_back(
          Key("axes", a, "values[" + std::to_string(v) + "]"),
          std::to_string(value_at.line + 1) + ":" + std::to_string(value_at.column + 1));
    }
  }
}

std::string SweepLocations::Name(const std::string& field, int axis,
                                 const std::string& axis_field) const {
  std::string name = "sweep";
  if (!field.empty()) name += "." + field;
  if (axis >= 0) name += "[" + std::to_string(axis) + "]";
  if (!axis_field.empty()) name += "." + axis_field;
  // The most precise place the file has: the field, else its axis, else the block.
  const std::string unindexed = axis_field.substr(0, axis_field.find('['));
  for (const std::string& key : {Key(field, axis, axis_field), Key(field, axis, unindexed),
                                 Key(field, axis, ""), Key("", -1, "")}) {
    for (const auto& [k, place] : places_) {
      if (k == key && !place.empty()) return file_ + ":" + place + ": " + name;
    }
  }
  return file_.empty() ? name : file_ + ": " + name;
}

std::string RunHash(const ExperimentSpec& spec) {
  ExperimentSpec canonical = spec;
  canonical.clear_run_dir();
  canonical.clear_partition();
  canonical.clear_domain_id();
  canonical.clear_sweep();
  uint64_t h = 1469598103934665603ull;
  for (char c : to_text(canonical)) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ull;
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

SweepPlan ExpandSweep(const ExperimentSpec& spec, const SweepLocations& where) {
  const SweepSpec& sweep = spec.sweep();
  auto fail = [&](const std::string& name, const std::string& why) -> void {
    throw SpecError(name + ": " + why);
  };
  SweepPlan plan;
  std::set<std::string> paths;
  for (int a = 0; a < sweep.axes_size(); ++a) {
    const SweepSpec::Axis& axis = sweep.axes(a);
    const std::string head = Head(axis.path());
    if (axis.path().empty())
      fail(where.Name("axes", a, "path"),
           "an axis needs a path (a --set path, e.g. controller.eps_c)");
    if (!paths.insert(axis.path()).second)
      fail(where.Name("axes", a, "path"), "\"" + axis.path() + "\" is already an axis");
    for (const char* own : {"seed", "run_dir", "partition", "domain_id", "sweep"}) {
      if (head == own) {
        fail(where.Name("axes", a, "path"),
             "\"" + axis.path() + "\" is not for an axis: " +
                 (head == "seed" ? std::string("seeds come from sweep.repeats or sweep.seeds")
                                 : "the sweep sets " + head + " of each run itself"));
      }
    }
    const bool range = axis.min() != 0 || axis.max() != 0 || axis.log_scale() || axis.integer();
    if (sweep.design() == SweepSpec::RANDOM) {
      if (axis.values_size() == 0) {
        if (!(std::isfinite(axis.min()) && std::isfinite(axis.max()) && axis.min() < axis.max()))
          fail(where.Name("axes", a, "min"),
               "the random design needs values, or min < max (finite)");
        if (axis.log_scale() && !(axis.min() > 0))
          fail(where.Name("axes", a, "min"), "log_scale needs min > 0");
      } else if (range) {
        fail(where.Name("axes", a, "values"), "give values or a range (min, max), not both");
      }
    } else {
      if (range)
        fail(where.Name("axes", a, "min"),
             "min, max, log_scale and integer are for the random design");
      if (axis.values_size() == 0)
        fail(where.Name("axes", a, "values"), "an axis needs at least one value");
    }
    plan.paths.push_back(axis.path());
  }
  if (sweep.repeats() > 0 && sweep.seeds_size() > 0)
    fail(where.Name("repeats"), "give repeats or seeds, not both");
  if (sweep.design() != SweepSpec::RANDOM && sweep.samples() > 0)
    fail(where.Name("samples"), "samples is for the random design");

  // The points: one value per axis.
  std::vector<std::vector<std::string>> points;
  const int n_axes = sweep.axes_size();
  switch (sweep.design()) {
    case SweepSpec::GRID: {
      size_t count = 1;
      for (const auto& axis : sweep.axes()) {
        count *= static_cast<size_t>(axis.values_size());
        if (count > kMaxRuns)
          fail(where.Name("axes"), "more than " + std::to_string(kMaxRuns) + " points");
      }
      for (size_t p = 0; p < count; ++p) {
        // The last axis varies fastest.
        std::vector<std::string> values(static_cast<size_t>(n_axes));
        size_t rest = p;
        for (int a = n_axes - 1; a >= 0; --a) {
          const auto n = static_cast<size_t>(sweep.axes(a).values_size());
          values[static_cast<size_t>(a)] = sweep.axes(a).values(static_cast<int>(rest % n));
          rest /= n;
        }
        points.push_back(std::move(values));
      }
      break;
    }
    case SweepSpec::LIST: {
      for (int a = 1; a < n_axes; ++a) {
        if (sweep.axes(a).values_size() != sweep.axes(0).values_size()) {
          fail(where.Name("axes", a, "values"),
               std::to_string(sweep.axes(a).values_size()) + " values, but sweep.axes[0] has " +
                   std::to_string(sweep.axes(0).values_size()) +
                   " (the list design takes value i of every axis)");
        }
      }
      const int n = n_axes == 0 ? 1 : sweep.axes(0).values_size();
      for (int i = 0; i < n; ++i) {
        std::vector<std::string> values;
        for (const auto& axis : sweep.axes()) values.push_back(axis.values(i));
        points.push_back(std::move(values));
      }
      break;
    }
    case SweepSpec::RANDOM: {
      if (sweep.samples() == 0) fail(where.Name("samples"), "the random design needs samples > 0");
      if (sweep.samples() > kMaxRuns)
        fail(where.Name("samples"), "more than " + std::to_string(kMaxRuns) + " points");
      std::mt19937_64 rng(sweep.design_seed() != 0 ? sweep.design_seed() : spec.seed());
      for (uint32_t p = 0; p < sweep.samples(); ++p) {
        std::vector<std::string> values;
        for (const auto& axis : sweep.axes()) {
          const double u = Uniform(rng);
          if (axis.values_size() > 0) {
            const auto i =
                std::min(static_cast<int>(u * axis.values_size()), axis.values_size() - 1);
            values.push_back(axis.values(i));
            continue;
          }
          double x = axis.log_scale() ? std::exp(std::log(axis.min()) +
                                                 u * (std::log(axis.max()) - std::log(axis.min())))
                                      : axis.min() + u * (axis.max() - axis.min());
          if (axis.integer()) x = std::round(x);
          values.push_back(axis.integer() ? std::to_string(static_cast<long long>(x))
                                          : FormatDouble(x));
        }
        points.push_back(std::move(values));
      }
      break;
    }
    default:
      fail(where.Name("design"), "unknown design " + std::to_string(sweep.design()));
  }

  std::vector<uint64_t> seeds(sweep.seeds().begin(), sweep.seeds().end());
  if (seeds.empty()) {
    for (uint32_t k = 0; k < std::max<uint32_t>(1, sweep.repeats()); ++k)
      seeds.push_back(spec.seed() + k);
  }
  if (points.size() * seeds.size() > kMaxRuns)
    fail(where.Name(""), std::to_string(points.size() * seeds.size()) +
                             " runs; a sweep has at most " + std::to_string(kMaxRuns));

  ExperimentSpec base = spec;
  base.clear_sweep();
  std::map<std::string, size_t> seen;  // hash -> run index
  for (size_t p = 0; p < points.size(); ++p) {
    ExperimentSpec at_point = base;
    for (int a = 0; a < n_axes; ++a) {
      const std::string assignment = sweep.axes(a).path() + "=" + points[p][static_cast<size_t>(a)];
      try {
        apply_override(assignment, at_point);
      } catch (const SpecError& e) {
        // apply_override names "--set path=value"; the axis is what the user
        // wrote. Its complaint is about the path or about this value.
        std::string why = e.what();
        if (why.rfind("--set ", 0) == 0) why = why.substr(6);
        const SweepSpec::Axis& axis = sweep.axes(a);
        // A value that the field does not take: "'x' is not a valid double",
        // or a message value's parse error "path=value:line:column: ...".
        const size_t n = assignment.size();
        const bool about_value =
            why.find("is not a valid") != std::string::npos ||
            (why.compare(0, n, assignment) == 0 && why.size() > n + 1 && why[n] == ':' &&
             std::isdigit(static_cast<unsigned char>(why[n + 1])));
        std::string field = "path";
        if (about_value) {
          field = "values";
          for (int v = 0; v < axis.values_size(); ++v) {
            if (axis.values(v) == points[p][static_cast<size_t>(a)]) {
              field = "values[" + std::to_string(v) + "]";
              break;
            }
          }
        }
        fail(where.Name("axes", a, field), why);
      }
    }
    for (uint64_t seed : seeds) {
      SweepRun run;
      run.index = plan.runs.size();
      run.point = p;
      run.values = points[p];
      run.seed = seed;
      run.spec = at_point;
      run.spec.set_seed(seed);
      try {
        validate_spec(run.spec);
      } catch (const SpecError& e) {
        std::string values;
        for (int a = 0; a < n_axes; ++a)
          values += (a ? ", " : "") + plan.paths[static_cast<size_t>(a)] + "=" +
                    points[p][static_cast<size_t>(a)];
        fail(where.Name("axes"), "the run with " +
                                     (values.empty() ? std::string("no axes") : values) +
                                     " is not a valid spec: " + e.what());
      }
      run.hash = RunHash(run.spec);
      const auto [it, fresh] = seen.emplace(run.hash, run.index);
      if (!fresh) {
        const SweepRun& other = plan.runs[it->second];
        std::string a_text, b_text;
        for (int a = 0; a < n_axes; ++a) {
          a_text += (a ? ", " : "") + other.values[static_cast<size_t>(a)];
          b_text += (a ? ", " : "") + run.values[static_cast<size_t>(a)];
        }
        fail(where.Name("axes"), "the points (" + a_text + ") and (" + b_text + ") with seed " +
                                     std::to_string(seed) +
                                     " are the same run (the same resolved spec)");
      }
      plan.runs.push_back(std::move(run));
    }
  }
  plan.points = points.size();
  return plan;
}

}  // namespace direx::sweep
