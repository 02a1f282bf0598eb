#include "services/runtime/spec_check.h"

#include <arpa/inet.h>
#include <google/protobuf/message.h>

#include <cmath>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "direx/idl/field_range.pb.h"

namespace direx {
namespace {

using google::protobuf::FieldDescriptor;
using google::protobuf::Message;
using google::protobuf::Reflection;

std::string number_text(double v) {
  std::ostringstream out;
  out.precision(10);
  out << v;
  return out.str();
}

// "(0, 10]", "[0, inf)"; empty when the range has no bounds.
std::string interval_text(const FieldRange& r) {
  const bool has_min = r.has_min() || r.default_or_positive();
  const double min = r.default_or_positive() ? 0 : r.min();
  const bool min_open = r.default_or_positive() || r.min_exclusive();
  if (!has_min && !r.has_max()) return {};
  std::string text = has_min ? (min_open ? "(" : "[") + number_text(min) : "(-inf";
  text += ", ";
  text += r.has_max() ? number_text(r.max()) + (r.max_exclusive() ? ")" : "]") : "inf)";
  return text;
}

std::string allowed_text(const FieldRange& r) {
  std::string text = interval_text(r);
  text = text.empty() ? "any finite number" : "in " + text;
  if (r.allow_inf()) text += " or +-inf";
  if (r.default_or_positive() || r.zero_is_default()) text += " (0 keeps the default)";
  return text;
}

// Empty if `v` is allowed, else why not.
std::string check_number(double v, const FieldRange& r, bool floating) {
  if (floating && std::isnan(v)) return "is not a number; allowed: " + allowed_text(r);
  if (floating && std::isinf(v) && !r.allow_inf())
    return "is not finite; allowed: " + allowed_text(r);
  if (v == 0 && (r.zero_is_default() || r.default_or_positive())) return {};
  const bool has_min = r.has_min() || r.default_or_positive();
  const double min = r.default_or_positive() ? 0 : r.min();
  const bool min_open = r.default_or_positive() || r.min_exclusive();
  const bool low = has_min && (min_open ? !(v > min) : !(v >= min));
  const bool high = r.has_max() && (r.max_exclusive() ? !(v < r.max()) : !(v <= r.max()));
  if (low || high) return "must be " + allowed_text(r);
  return {};
}

bool is_ipv4(const std::string& s) {
  in_addr address{};
  return inet_pton(AF_INET, s.c_str(), &address) == 1;
}

// "a.b.c.d" or "a.b.c.d:port" with a port in 1..65535.
bool is_ipv4_endpoint(const std::string& s) {
  const size_t colon = s.find(':');
  if (colon == std::string::npos) return is_ipv4(s);
  const std::string port = s.substr(colon + 1);
  if (port.empty() || port.size() > 5 || port.find_first_not_of("0123456789") != std::string::npos)
    return false;
  const long n = std::stol(port);
  return is_ipv4(s.substr(0, colon)) && n >= 1 && n <= 65535;
}

std::string check_string(const std::string& s, const FieldRange& r) {
  if (s.empty() && r.zero_is_default()) return {};
  if (r.ipv4_address() && !is_ipv4(s)) return "is not an IPv4 address (a.b.c.d)";
  if (r.ipv4_endpoint() && !is_ipv4_endpoint(s))
    return "is not an IPv4 address with an optional port (a.b.c.d or a.b.c.d:port)";
  if (r.one_of_size() > 0) {
    std::string list;
    for (const std::string& choice : r.one_of()) {
      if (s == choice) return {};
      list += (list.empty() ? "" : ", ") + choice;
    }
    return "is not one of " + list;
  }
  if (r.path_component() &&
      (s.empty() || s == "." || s == ".." || s.find('/') != std::string::npos)) {
    return "must be one path component (no '/', not empty, '.' or '..')";
  }
  return {};
}

std::string quoted(const std::string& s) { return "\"" + s + "\""; }

void check_field(const Message& message, const FieldDescriptor* field, FieldPath& path,
                 std::vector<RangeViolation>& out);

void check_message(const Message& message, FieldPath& path, std::vector<RangeViolation>& out) {
  const auto* descriptor = message.GetDescriptor();
  for (int i = 0; i < descriptor->field_count(); ++i) {
    check_field(message, descriptor->field(i), path, out);
  }
}

// The value of element `index` (-1: singular) as a violation message, or empty.
std::string check_value(const Message& message, const FieldDescriptor* field, int index,
                        const FieldRange& r, FieldPath& path, std::vector<RangeViolation>& out) {
  const Reflection* ref = message.GetReflection();
  const bool rep = index >= 0;
  auto number = [&](double v, bool floating, const std::string& shown) -> std::string {
    FieldRange bounds = r;
    const bool is_unsigned = field->cpp_type() == FieldDescriptor::CPPTYPE_UINT32 ||
                             field->cpp_type() == FieldDescriptor::CPPTYPE_UINT64;
    if (is_unsigned && !bounds.has_min() && !bounds.default_or_positive()) bounds.set_min(0);
    const std::string why = check_number(v, bounds, floating);
    return why.empty() ? why : "= " + shown + ": " + why;
  };
  switch (field->cpp_type()) {
    case FieldDescriptor::CPPTYPE_DOUBLE: {
      const double v =
          rep ? ref->GetRepeatedDouble(message, field, index) : ref->GetDouble(message, field);
      return number(v, true, number_text(v));
    }
    case FieldDescriptor::CPPTYPE_FLOAT: {
      const double v =
          rep ? ref->GetRepeatedFloat(message, field, index) : ref->GetFloat(message, field);
      return number(v, true, number_text(v));
    }
    case FieldDescriptor::CPPTYPE_INT32: {
      const auto v =
          rep ? ref->GetRepeatedInt32(message, field, index) : ref->GetInt32(message, field);
      return number(v, false, std::to_string(v));
    }
    case FieldDescriptor::CPPTYPE_INT64: {
      const auto v =
          rep ? ref->GetRepeatedInt64(message, field, index) : ref->GetInt64(message, field);
      return number(static_cast<double>(v), false, std::to_string(v));
    }
    case FieldDescriptor::CPPTYPE_UINT32: {
      const auto v =
          rep ? ref->GetRepeatedUInt32(message, field, index) : ref->GetUInt32(message, field);
      return number(v, false, std::to_string(v));
    }
    case FieldDescriptor::CPPTYPE_UINT64: {
      const auto v =
          rep ? ref->GetRepeatedUInt64(message, field, index) : ref->GetUInt64(message, field);
      return number(static_cast<double>(v), false, std::to_string(v));
    }
    case FieldDescriptor::CPPTYPE_ENUM: {
      const int v = rep ? ref->GetRepeatedEnumValue(message, field, index)
                        : ref->GetEnumValue(message, field);
      if (field->enum_type()->FindValueByNumber(v) != nullptr) return {};
      std::string names;
      for (int i = 0; i < field->enum_type()->value_count(); ++i) {
        names += (names.empty() ? "" : ", ") + field->enum_type()->value(i)->name();
      }
      return "= " + std::to_string(v) + ": not a value of " + field->enum_type()->name() + " (" +
             names + ")";
    }
    case FieldDescriptor::CPPTYPE_STRING: {
      const std::string v =
          rep ? ref->GetRepeatedString(message, field, index) : ref->GetString(message, field);
      const std::string why = check_string(v, r);
      return why.empty() ? why : "= " + quoted(v) + ": " + why;
    }
    case FieldDescriptor::CPPTYPE_MESSAGE: {
      check_message(
          rep ? ref->GetRepeatedMessage(message, field, index) : ref->GetMessage(message, field),
          path, out);
      return {};
    }
    case FieldDescriptor::CPPTYPE_BOOL:
      return {};
  }
  return {};
}

void check_field(const Message& message, const FieldDescriptor* field, FieldPath& path,
                 std::vector<RangeViolation>& out) {
  const Reflection* ref = message.GetReflection();
  const FieldRange& r = field->options().GetExtension(range);
  if (field->is_repeated()) {
    const int size = ref->FieldSize(message, field);
    if (r.max_count() > 0 && size > static_cast<int>(r.max_count())) {
      path.push_back({field, static_cast<int>(r.max_count())});
      out.push_back({path, "has " + std::to_string(size) + " elements; at most " +
                               std::to_string(r.max_count()) + " are allowed"});
      path.pop_back();
    }
    for (int i = 0; i < size; ++i) {
      path.push_back({field, i});
      std::string why = check_value(message, field, i, r, path, out);
      if (!why.empty()) out.push_back({path, std::move(why)});
      path.pop_back();
    }
    return;
  }
  // An unset field with presence (proto3 optional, a sub-message) keeps its default.
  if (field->has_presence() && !ref->HasField(message, field)) return;
  path.push_back({field, -1});
  std::string why = check_value(message, field, -1, r, path, out);
  if (!why.empty()) out.push_back({path, std::move(why)});
  path.pop_back();
}

}  // namespace

std::vector<RangeViolation> check_ranges(const Message& message) {
  std::vector<RangeViolation> out;
  FieldPath path;
  check_message(message, path, out);
  return out;
}

std::string path_text(const FieldPath& path) {
  std::string text;
  for (const FieldPathStep& step : path) {
    if (!text.empty()) text += ".";
    text += step.field->name();
    if (step.index >= 0) text += "[" + std::to_string(step.index) + "]";
  }
  return text;
}

std::string check_number_field(const google::protobuf::Descriptor* type, const std::string& path,
                               double value) {
  const auto bad = [&](const std::string& why) {
    return std::invalid_argument(type->name() + " has no field '" + path + "': " + why);
  };
  std::unique_ptr<Message> message(
      google::protobuf::MessageFactory::generated_factory()->GetPrototype(type)->New());
  // Only the named field is set, so the only violation can be its own.
  Message* at = message.get();
  std::size_t begin = 0;
  while (true) {
    const std::size_t dot = path.find('.', begin);
    const std::string name = path.substr(begin, dot == std::string::npos ? dot : dot - begin);
    const FieldDescriptor* field = at->GetDescriptor()->FindFieldByName(name);
    if (field == nullptr) throw bad("no '" + name + "' in " + at->GetDescriptor()->full_name());
    if (field->is_repeated()) throw bad("'" + name + "' is repeated");
    if (dot == std::string::npos) {
      if (field->cpp_type() != FieldDescriptor::CPPTYPE_DOUBLE) throw bad("not a double");
      at->GetReflection()->SetDouble(at, field, value);
      break;
    }
    if (field->cpp_type() != FieldDescriptor::CPPTYPE_MESSAGE) throw bad("not a message");
    at = at->GetReflection()->MutableMessage(at, field);
    begin = dot + 1;
  }
  const std::vector<RangeViolation> violations = check_ranges(*message);
  return violations.empty() ? std::string()
                            : path_text(violations.front().path) + " " + violations.front().message;
}

}  // namespace direx
