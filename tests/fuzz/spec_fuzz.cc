// libFuzzer target: the spec parser with --set overrides and the range check
// (services/runtime/spec.h, spec_check.h): the defaults, then the input as a
// spec file's text, then each line after a line "--set" as one override.
// Every bad input must end in a std::exception with a message (exit 2 in a
// service), never in a crash.
#include <google/protobuf/stubs/logging.h>

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

#include "services/runtime/spec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // Protobuf logs every string that is not UTF-8: silence, for speed.
  static const bool quiet = (google::protobuf::SetLogHandler(nullptr), true);
  (void)quiet;
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  const size_t marker = input.find("\n--set\n");
  const std::string_view text = input.substr(0, marker);
  try {
    direx::ExperimentSpec spec = direx::default_spec();
    direx::merge_spec_text(text, "fuzz.pbtxt", spec);
    if (marker != std::string_view::npos) {
      std::string_view rest = input.substr(marker + 7);
      while (!rest.empty()) {
        const size_t eol = rest.find('\n');
        const std::string_view line = rest.substr(0, eol);
        direx::apply_override(line, spec);
        rest = eol == std::string_view::npos ? std::string_view() : rest.substr(eol + 1);
      }
    }
    direx::validate_spec(spec);
    (void)direx::to_text(spec);
  } catch (const std::exception& e) {
    if (std::string_view(e.what()).empty()) __builtin_trap();  // an error must say what
  }
  return 0;
}
