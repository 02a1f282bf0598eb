// Saving and loading ESNs and conceptor networks as protobuf messages
// (idl/model.proto). Doubles are stored as doubles, so a round trip is
// bit-exact.
#pragma once

#include <string>

#include "direx/idl/learner_config.pb.h"
#include "direx/idl/model.pb.h"
#include "learner/conceptor.h"
#include "learner/esn.h"

namespace direx::learner {

/// EsnParams <-> direx.EsnParams.
void ToProto(const EsnParams& params, direx::EsnParams* out);
EsnParams FromProto(const direx::EsnParams& params);

/// direx.LoadingConfig -> LoadingParams; zero fields keep the defaults.
/// Throws std::invalid_argument naming a negative ridge.
LoadingParams FromProto(const direx::LoadingConfig& config);

/// An ESN (parameters, reservoir, readout) <-> direx.EsnModel.
void ToProto(const EsnModel& model, direx::EsnModel* out);
/// Throws std::invalid_argument naming the field whose size or values are bad.
EsnModel EsnFromProto(const direx::EsnModel& model);

/// A conceptor network (reservoir, loaded W or D, readout, primitives) <->
/// direx.Model. robot_id and version are left to the caller.
void ToProto(const ConceptorNetwork& network, direx::Model* out);
/// Throws std::invalid_argument naming the bad field.
ConceptorNetwork NetworkFromProto(const direx::Model& model);

/// Writes / reads a binary protobuf file; throws std::runtime_error naming
/// the path on I/O or parse failure.
void SaveModel(const direx::Model& model, const std::string& path);
direx::Model LoadModelFile(const std::string& path);

}  // namespace direx::learner
