#include "services/runtime/spec.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <memory>
#include <sstream>

#include "services/runtime/spec_check.h"

namespace direx {

extern const char* const kDefaultSpecText;  // generated from deploy/experiments/defaults.pbtxt

namespace {

using google::protobuf::FieldDescriptor;
using google::protobuf::Message;
using google::protobuf::Reflection;
using google::protobuf::TextFormat;

// Keeps the first error (the useful one) as "file:line:column: message",
// followed by the offending line and a caret, as compilers print them.
class CollectErrors : public google::protobuf::io::ErrorCollector {
 public:
  explicit CollectErrors(std::string source, std::string_view text = {})
      : source_(std::move(source)), text_(text) {}
  void AddError(int line, google::protobuf::io::ColumnNumber column,
                const std::string& message) override {
    if (!first_.empty()) return;
    const std::string line_text = line_of(line);
    // Protobuf points behind an unknown field name; point at its start.
    const std::string marker = "has no field named \"";
    if (const size_t at = message.find(marker); at != std::string::npos) {
      const size_t begin = at + marker.size();
      const std::string field = message.substr(begin, message.find('"', begin) - begin);
      if (const size_t found = line_text.find(field); found != std::string::npos) {
        column = static_cast<int>(found);
      }
    }
    first_ = source_ + ":" + std::to_string(line + 1) + ":" + std::to_string(column + 1) + ": " +
             message;
    if (!line_text.empty()) {
      first_ +=
          "\n    " + line_text + "\n    " + std::string(static_cast<size_t>(column), ' ') + "^";
    }
  }
  void AddWarning(int, google::protobuf::io::ColumnNumber, const std::string&) override {}
  const std::string& first() const { return first_; }

 private:
  std::string line_of(int line) const {
    size_t start = 0;
    for (int i = 0; i < line && start != std::string_view::npos; ++i) {
      start = text_.find('\n', start);
      if (start != std::string_view::npos) ++start;
    }
    if (start == std::string_view::npos || start >= text_.size()) return {};
    return std::string(text_.substr(start, text_.find('\n', start) - start));
  }

  std::string source_;
  std::string_view text_;
  std::string first_;
};

struct PathSegment {
  std::string name;
  bool indexed = false;
  size_t index = 0;
};

std::vector<PathSegment> parse_path(std::string_view path, std::string_view assignment) {
  std::vector<PathSegment> segments;
  size_t start = 0;
  while (start <= path.size()) {
    const size_t dot = path.find('.', start);
    std::string_view part =
        path.substr(start, dot == std::string_view::npos ? path.npos : dot - start);
    PathSegment seg;
    const size_t bracket = part.find('[');
    seg.name = std::string(part.substr(0, bracket));
    if (bracket != std::string_view::npos) {
      const size_t close = part.find(']', bracket);
      const std::string digits(part.substr(bracket + 1, close - bracket - 1));
      if (close == std::string_view::npos || digits.empty() ||
          digits.find_first_not_of("0123456789") != std::string::npos) {
        throw SpecError("--set " + std::string(assignment) + ": bad index in '" +
                        std::string(part) + "'");
      }
      seg.indexed = true;
      seg.index = std::stoul(digits);
    }
    if (seg.name.empty()) {
      throw SpecError("--set " + std::string(assignment) + ": empty field name in path");
    }
    segments.push_back(seg);
    if (dot == std::string_view::npos) break;
    start = dot + 1;
  }
  return segments;
}

std::string trim(std::string_view s) {
  const size_t b = s.find_first_not_of(" \t");
  const size_t e = s.find_last_not_of(" \t");
  return b == std::string_view::npos ? std::string() : std::string(s.substr(b, e - b + 1));
}

void set_scalar(Message& message, const FieldDescriptor* field, const std::string& value,
                std::string_view assignment) {
  // Text format needs quotes around strings; accept them bare on the command line.
  std::string text = value;
  if (field->cpp_type() == FieldDescriptor::CPPTYPE_STRING &&
      (text.empty() || text.front() != '"')) {
    text = "\"" + value + "\"";
  }
  if (!TextFormat::ParseFieldValueFromString(text, field, &message)) {
    throw SpecError("--set " + std::string(assignment) + ": '" + value + "' is not a valid " +
                    field->type_name() + " for field " + field->full_name());
  }
}

}  // namespace

ExperimentSpec default_spec() {
  ExperimentSpec spec;
  merge_spec_text(kDefaultSpecText, "defaults.pbtxt", spec);
  return spec;
}

namespace {

// Parses like merge_spec_text and records where each field was written.
void merge_spec_text(std::string_view text, const std::string& source, ExperimentSpec& spec,
                     TextFormat::ParseInfoTree* locations) {
  TextFormat::Parser parser;
  CollectErrors errors(source, text);
  parser.RecordErrorsTo(&errors);
  parser.WriteLocationsTo(locations);
  ExperimentSpec merged = spec;
  if (!parser.MergeFromString(std::string(text), &merged)) {
    throw SpecError(errors.first().empty() ? source + ": cannot parse" : errors.first());
  }
  spec = std::move(merged);
}

// One layer of the spec (defaults, the file) with its text and field locations.
struct Layer {
  std::string source;
  std::string text;
  std::unique_ptr<TextFormat::ParseInfoTree> locations =
      std::make_unique<TextFormat::ParseInfoTree>();
};

// "file:line:column" and the line with a caret, if `layer` wrote the field at `path`.
std::string located_in(const Layer& layer, const FieldPath& path) {
  const TextFormat::ParseInfoTree* tree = layer.locations.get();
  for (size_t i = 0; i + 1 < path.size() && tree != nullptr; ++i) {
    tree = tree->GetTreeForNested(path[i].field, path[i].index);
  }
  if (tree == nullptr || path.empty()) return {};
  const auto at = tree->GetLocation(path.back().field, path.back().index);
  if (at.line < 0) return {};
  std::string where =
      layer.source + ":" + std::to_string(at.line + 1) + ":" + std::to_string(at.column + 1);
  size_t start = 0;
  for (int i = 0; i < at.line && start != std::string::npos; ++i) {
    start = layer.text.find('\n', start);
    if (start != std::string::npos) ++start;
  }
  if (start != std::string::npos && start < layer.text.size()) {
    const std::string line = layer.text.substr(start, layer.text.find('\n', start) - start);
    where += "\n    " + line + "\n    " + std::string(static_cast<size_t>(at.column), ' ') + "^";
  }
  return where;
}

// Where the value at `path` came from: the last --set that wrote it or a
// message holding it, else the file's line, else the defaults' line.
std::string origin_of(const FieldPath& path, const std::vector<const Layer*>& layers,
                      const std::vector<std::string>& overrides) {
  for (auto it = overrides.rbegin(); it != overrides.rend(); ++it) {
    const size_t eq = it->find('=');
    if (eq == std::string::npos) continue;
    const auto segments = parse_path(trim(std::string_view(*it).substr(0, eq)), *it);
    bool prefix = segments.size() <= path.size();
    for (size_t i = 0; prefix && i < segments.size(); ++i) {
      prefix = segments[i].name == path[i].field->name() &&
               (!segments[i].indexed || static_cast<int>(segments[i].index) == path[i].index);
    }
    if (prefix) return "--set " + *it;
  }
  for (auto it = layers.rbegin(); it != layers.rend(); ++it) {
    std::string where = located_in(**it, path);
    if (!where.empty()) return where;
  }
  return {};
}

// Hosts (deploy/launcher/remote.h): names unique, every placement names one,
// and a run that spans hosts gives this machine an address they can reach.
void host_violations(const ExperimentSpec& spec, std::vector<RangeViolation>& out) {
  const auto* descriptor = ExperimentSpec::descriptor();
  const auto* hosts = descriptor->FindFieldByName("hosts");
  const auto* name = HostSpec::descriptor()->FindFieldByName("name");
  std::string names;
  for (int i = 0; i < spec.hosts_size(); ++i) {
    names += (names.empty() ? "" : ", ") + spec.hosts(i).name();
    for (int j = 0; j < i; ++j) {
      if (spec.hosts(j).name() == spec.hosts(i).name()) {
        out.push_back({{{hosts, i}, {name, -1}},
                       "= \"" + spec.hosts(i).name() + "\": host name appears twice (also hosts[" +
                           std::to_string(j) + "])"});
      }
    }
  }
  auto known = [&](const std::string& host) {
    for (const HostSpec& h : spec.hosts())
      if (h.name() == host) return true;
    return false;
  };
  const std::string list = names.empty() ? "no hosts are declared" : "hosts: " + names;
  const auto* services = descriptor->FindFieldByName("services");
  const auto* host = ServiceLaunch::descriptor()->FindFieldByName("host");
  for (int i = 0; i < spec.services_size(); ++i) {
    const std::string& h = spec.services(i).host();
    if (h.empty()) continue;
    if (!known(h)) {
      out.push_back({{{services, i}, {host, -1}}, "= \"" + h + "\": no such host (" + list + ")"});
    } else if (spec.network().interfaces().empty()) {
      out.push_back({{{services, i}, {host, -1}},
                     "= \"" + h +
                         "\": a service on another host needs network.interfaces to name this "
                         "machine's address that the hosts reach (the default is loopback only)"});
    }
  }
  const auto* discovery = descriptor->FindFieldByName("discovery");
  const auto& d = spec.discovery();
  if (!d.host().empty() && !known(d.host())) {
    out.push_back(
        {{{discovery, -1}, {DiscoveryServerLaunch::descriptor()->FindFieldByName("host"), -1}},
         "= \"" + d.host() + "\": no such host (" + list + ")"});
  }
  if (d.start() && spec.network().discovery_server().empty()) {
    out.push_back(
        {{{discovery, -1}, {DiscoveryServerLaunch::descriptor()->FindFieldByName("start"), -1}},
         "= true: network.discovery_server must give the server's ip:port"});
  }
}

// Ranges from the protos (spec_check.h), then what crosses fields.
std::vector<RangeViolation> violations_of(const ExperimentSpec& spec) {
  std::vector<RangeViolation> out = check_ranges(spec);
  const auto* descriptor = ExperimentSpec::descriptor();
  const auto* services = descriptor->FindFieldByName("services");
  const auto* robots = descriptor->FindFieldByName("robots");
  for (int i = 0; i < spec.services_size(); ++i) {
    const uint32_t instances = spec.services(i).instances();
    if (instances > static_cast<uint32_t>(std::max(1, spec.robots_size()))) {
      out.push_back(
          {{{services, i}, {ServiceLaunch::descriptor()->FindFieldByName("instances"), -1}},
           "= " + std::to_string(instances) + ": more instances than robots (" +
               std::to_string(spec.robots_size()) + ")"});
    }
  }
  host_violations(spec, out);
  for (int i = 0; i < spec.robots_size(); ++i) {
    for (int j = 0; j < i; ++j) {
      if (spec.robots(j).id() == spec.robots(i).id()) {
        out.push_back({{{robots, i}, {RobotSpec::descriptor()->FindFieldByName("id"), -1}},
                       "= " + std::to_string(spec.robots(i).id()) +
                           ": robot id appears twice (also robots[" + std::to_string(j) + "])"});
      }
    }
  }
  return out;
}

void throw_first(const std::vector<RangeViolation>& violations,
                 const std::vector<const Layer*>& layers,
                 const std::vector<std::string>& overrides) {
  if (violations.empty()) return;
  const RangeViolation& v = violations.front();
  const std::string origin = origin_of(v.path, layers, overrides);
  // The caret line goes after the message, as compilers print it.
  const size_t newline = origin.find('\n');
  const std::string head = origin.substr(0, newline);
  std::string text = (head.empty() ? "" : head + ": ") + path_text(v.path) + " " + v.message;
  if (newline != std::string::npos) text += origin.substr(newline);
  if (violations.size() > 1) text += "\n(" + std::to_string(violations.size() - 1) + " more)";
  throw SpecError(text);
}

}  // namespace

void merge_spec_text(std::string_view text, const std::string& source, ExperimentSpec& spec) {
  merge_spec_text(text, source, spec, nullptr);
}

void apply_override(std::string_view assignment, ExperimentSpec& spec) {
  const size_t eq = assignment.find('=');
  if (eq == std::string_view::npos || eq == 0) {
    throw SpecError("--set " + std::string(assignment) + ": expected path=value");
  }
  const auto segments = parse_path(trim(assignment.substr(0, eq)), assignment);
  const std::string value = trim(assignment.substr(eq + 1));

  Message* message = &spec;
  for (size_t i = 0; i < segments.size(); ++i) {
    const PathSegment& seg = segments[i];
    const bool last = i + 1 == segments.size();
    const FieldDescriptor* field = message->GetDescriptor()->FindFieldByName(seg.name);
    if (field == nullptr) {
      throw SpecError("--set " + std::string(assignment) + ": no field '" + seg.name + "' in " +
                      message->GetDescriptor()->full_name());
    }
    const Reflection* reflection = message->GetReflection();
    if (field->is_repeated() && field->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) {
      if (!seg.indexed) {
        throw SpecError("--set " + std::string(assignment) + ": field " + field->full_name() +
                        " is repeated: give an index, e.g. " + seg.name + "[0]");
      }
      const auto size = static_cast<size_t>(reflection->FieldSize(*message, field));
      if (seg.index > size) {
        throw SpecError("--set " + std::string(assignment) + ": index " +
                        std::to_string(seg.index) + " of " + field->full_name() + " is beyond " +
                        std::to_string(size) + " (use " + std::to_string(size) + " to append)");
      }
      Message* element = seg.index == size ? reflection->AddMessage(message, field)
                                           : reflection->MutableRepeatedMessage(
                                                 message, field, static_cast<int>(seg.index));
      if (last) {
        CollectErrors errors("--set " + std::string(assignment));
        TextFormat::Parser parser;
        parser.RecordErrorsTo(&errors);
        if (!parser.MergeFromString(value.size() > 1 && value.front() == '{'
                                        ? value.substr(1, value.size() - 2)
                                        : value,
                                    element)) {
          throw SpecError(errors.first());
        }
      }
      message = element;
      continue;
    }
    if (seg.indexed) {
      throw SpecError("--set " + std::string(assignment) + ": field " + field->full_name() +
                      " cannot be indexed here");
    }
    if (field->cpp_type() == FieldDescriptor::CPPTYPE_MESSAGE) {
      Message* child = reflection->MutableMessage(message, field);
      if (last) {
        CollectErrors errors("--set " + std::string(assignment));
        TextFormat::Parser parser;
        parser.RecordErrorsTo(&errors);
        const std::string body =
            value.size() > 1 && value.front() == '{' ? value.substr(1, value.size() - 2) : value;
        if (!parser.MergeFromString(body, child)) throw SpecError(errors.first());
      }
      message = child;
      continue;
    }
    if (!last) {
      throw SpecError("--set " + std::string(assignment) + ": field " + field->full_name() +
                      " is not a message, so '" + segments[i + 1].name + "' cannot follow it");
    }
    if (field->is_repeated()) {
      reflection->ClearField(message, field);
      std::stringstream list(value);
      std::string item;
      while (std::getline(list, item, ',')) set_scalar(*message, field, trim(item), assignment);
    } else {
      set_scalar(*message, field, value, assignment);
    }
  }
}

void validate_spec(const ExperimentSpec& spec) { throw_first(violations_of(spec), {}, {}); }

ExperimentSpec load_spec(const std::string& path, const std::vector<std::string>& overrides) {
  ExperimentSpec spec;
  Layer defaults{"defaults.pbtxt", kDefaultSpecText};
  merge_spec_text(defaults.text, defaults.source, spec, defaults.locations.get());
  Layer file{path, {}};
  if (!path.empty()) {
    std::ifstream in(path);
    if (!in) throw SpecError(path + ": cannot open the spec file");
    std::stringstream text;
    text << in.rdbuf();
    file.text = text.str();
    merge_spec_text(file.text, path, spec, file.locations.get());
  }
  for (const auto& assignment : overrides) apply_override(assignment, spec);
  if (spec.robots().empty()) spec.add_robots()->set_kind(SPHERE);
  throw_first(violations_of(spec), {&defaults, &file}, overrides);
  return spec;
}

std::string to_text(const google::protobuf::Message& message) {
  std::string out;
  TextFormat::Printer printer;
  printer.PrintToString(message, &out);
  return out;
}

}  // namespace direx
