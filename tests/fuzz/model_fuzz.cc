// libFuzzer target: the model loader, what the player does with a `models`
// sample or a model file (learner/model_io.h): parse direx.Model, then build
// the conceptor network and the ESN it holds. Bad sizes or values must be
// refused with std::invalid_argument, never read out of bounds.
#include <google/protobuf/stubs/logging.h>

#include <cstddef>
#include <cstdint>
#include <stdexcept>

#include "learner/model_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // Protobuf logs every string that is not UTF-8: silence, for speed.
  static const bool quiet = (google::protobuf::SetLogHandler(nullptr), true);
  (void)quiet;
  direx::Model model;
  if (!model.ParseFromArray(data, static_cast<int>(size))) return 0;
  try {
    direx::learner::NetworkFromProto(model);
  } catch (const std::invalid_argument&) {
  }
  if (model.has_esn()) {
    try {
      direx::learner::EsnFromProto(model.esn());
    } catch (const std::invalid_argument&) {
    }
  }
  return 0;
}
