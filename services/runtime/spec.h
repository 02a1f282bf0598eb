// Loading the experiment spec (idl/experiment.proto, protobuf text format).
//
// A spec is resolved in three layers: the defaults (deploy/experiments/
// defaults.pbtxt, compiled in: the one place where defaults live), then the
// spec file, then `--set path=value` overrides. Errors name the file, line,
// column and field; nothing starts on an error.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "direx/idl/experiment.pb.h"

namespace direx {

// Bad spec input: the message names file:line:column or the --set argument.
class SpecError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The compiled-in defaults, with no robots.
ExperimentSpec default_spec();

// Parses protobuf text `text` (named `source` in errors) on top of `spec`:
// every field named in the text is set, even to zero; repeated fields append.
void merge_spec_text(std::string_view text, const std::string& source, ExperimentSpec& spec);

// Applies one override "path=value". A path is dotted field names, with [i]
// to index repeated messages ([size] appends): "controller.eps_c=0.2",
// "robots[0].kind=HEXAPOD", "network.interfaces=127.0.0.1,10.0.0.2" (a
// repeated scalar is replaced by the comma-separated list). A message field
// takes text format: "sim.sphere={diameter: 2}".
void apply_override(std::string_view assignment, ExperimentSpec& spec);

// defaults + file (if `path` is not empty) + overrides, then completed (one
// sphere robot if none is given) and validated. Throws SpecError.
ExperimentSpec load_spec(const std::string& path, const std::vector<std::string>& overrides);

// Checks ranges that protobuf cannot express. Throws SpecError naming the field.
void validate_spec(const ExperimentSpec& spec);

// Protobuf text format, as written to runs/<id>/spec.pbtxt.
std::string to_text(const google::protobuf::Message& message);

}  // namespace direx
