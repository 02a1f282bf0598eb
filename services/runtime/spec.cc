#include "services/runtime/spec.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/io/tokenizer.h>
#include <google/protobuf/text_format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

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
      first_ += "\n    " + line_text + "\n    " + std::string(static_cast<size_t>(column), ' ') + "^";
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
    std::string_view part = path.substr(start, dot == std::string_view::npos ? path.npos : dot - start);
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

void merge_spec_text(std::string_view text, const std::string& source, ExperimentSpec& spec) {
  TextFormat::Parser parser;
  CollectErrors errors(source, text);
  parser.RecordErrorsTo(&errors);
  ExperimentSpec merged = spec;
  if (!parser.MergeFromString(std::string(text), &merged)) {
    throw SpecError(errors.first().empty() ? source + ": cannot parse" : errors.first());
  }
  spec = std::move(merged);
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
      Message* element = seg.index == size
                             ? reflection->AddMessage(message, field)
                             : reflection->MutableRepeatedMessage(message, field, static_cast<int>(seg.index));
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

void validate_spec(const ExperimentSpec& spec) {
  if (spec.domain_id() > 232) {
    throw SpecError("domain_id " + std::to_string(spec.domain_id()) +
                    " is out of range: Fast DDS ports allow 0..232 (use 0..101 for parallel runs)");
  }
  // NaN compares false: `!(x >= 0)` catches it with the negatives.
  if (!(spec.duration_s() >= 0) || std::isinf(spec.duration_s()))
    throw SpecError("duration_s must be a finite number of simulated seconds >= 0");
  // Keyed DDS topics hold at most 256 instances (services/runtime/dds_bus.cc).
  if (spec.robots_size() > 256) {
    throw SpecError("robots: " + std::to_string(spec.robots_size()) +
                    " robots; a run serves at most 256");
  }
  for (int i = 0; i < spec.services_size(); ++i) {
    const uint32_t instances = spec.services(i).instances();
    if (instances > static_cast<uint32_t>(std::max(1, spec.robots_size()))) {
      throw SpecError("services[" + std::to_string(i) + "].instances " + std::to_string(instances) +
                      ": more instances than robots (" + std::to_string(spec.robots_size()) + ")");
    }
  }
  std::vector<uint32_t> ids;
  for (const auto& robot : spec.robots()) {
    for (uint32_t id : ids) {
      if (id == robot.id()) throw SpecError("robots: robot id " + std::to_string(id) + " appears twice");
    }
    ids.push_back(robot.id());
  }
}

ExperimentSpec load_spec(const std::string& path, const std::vector<std::string>& overrides) {
  ExperimentSpec spec = default_spec();
  if (!path.empty()) {
    std::ifstream in(path);
    if (!in) throw SpecError(path + ": cannot open the spec file");
    std::stringstream text;
    text << in.rdbuf();
    merge_spec_text(text.str(), path, spec);
  }
  for (const auto& assignment : overrides) apply_override(assignment, spec);
  if (spec.robots().empty()) spec.add_robots()->set_kind(SPHERE);
  validate_spec(spec);
  return spec;
}

std::string to_text(const google::protobuf::Message& message) {
  std::string out;
  TextFormat::Printer printer;
  printer.PrintToString(message, &out);
  return out;
}

}  // namespace direx
