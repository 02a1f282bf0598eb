// The one range check of the experiment spec, read from the protos' own field
// list: every field declares its allowed values beside itself with the
// `(direx.range)` option (idl/field_range.proto), and `check_ranges` walks a
// message by its descriptors and checks each field against them. A field
// without an annotation is still checked for what no field may hold: NaN, an
// infinity (unless the range allows it), an enum number the enum does not name.
//
//   for (const RangeViolation& v : check_ranges(spec))
//     std::cerr << path_text(v.path) << ": " << v.message << "\n";
//   // sim.control_dt = -0.01: must be in (0, 10] (0 keeps the default)
#pragma once

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>

#include <string>
#include <vector>

namespace direx {

// One step of a field path: the field and, for a repeated field, the element
// index (-1 for a singular field).
struct FieldPathStep {
  const google::protobuf::FieldDescriptor* field = nullptr;
  int index = -1;
};
using FieldPath = std::vector<FieldPathStep>;

struct RangeViolation {
  FieldPath path;
  std::string message;  // "= -0.01: must be in (0, 10] (0 keeps the default)"
};

// Every field of `message` (recursively, set sub-messages only) that its range
// or finiteness rejects, in field order.
std::vector<RangeViolation> check_ranges(const google::protobuf::Message& message);

// "sim.sphere.diameter", "robots[3].kind".
std::string path_text(const FieldPath& path);

// The same check for one value a running component is asked to take (a runtime
// parameter, idl/parameter.proto): `path` names a singular double field of
// `type` ("eps_c", "noise.strength"). Empty when `value` is allowed, else why
// not, as for a spec: "eps_c = 7: must be in [0, 5]". Throws
// std::invalid_argument when `path` names no such field.
std::string check_number_field(const google::protobuf::Descriptor* type, const std::string& path,
                               double value);

}  // namespace direx
