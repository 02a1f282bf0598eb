// The fuzz targets' bodies, built into the normal gtest suite (g++, and the
// sanitizer builds of deploy/test.sh): each runs on every file of its seed
// corpus (tests/fuzz/corpus/<target>/) and of its regressions
// (tests/fuzz/regressions/<target>/, one file per crash the fuzzer found,
// named after what it broke). A crash here fails the suite.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#define LLVMFuzzerTestOneInput FuzzEnvelope
#include "tests/fuzz/envelope_fuzz.cc"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput FuzzSpec
#include "tests/fuzz/spec_fuzz.cc"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput FuzzMcap
#include "tests/fuzz/mcap_fuzz.cc"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput FuzzModel
#include "tests/fuzz/model_fuzz.cc"
#undef LLVMFuzzerTestOneInput

namespace {

namespace fs = std::filesystem;

// Runs `target` on every input of `name`; returns how many there were.
size_t RunInputs(const std::string& name, int (*target)(const uint8_t*, size_t)) {
  size_t inputs = 0;
  for (const char* kind : {"corpus", "regressions"}) {
    const fs::path dir = fs::path(DIREX_SOURCE_DIR) / "tests/fuzz" / kind / name;
    if (!fs::is_directory(dir)) continue;
    for (const auto& entry : fs::directory_iterator(dir)) {
      std::string bytes(static_cast<size_t>(fs::file_size(entry.path())), '\0');
      std::ifstream(entry.path(), std::ios::binary)
          .read(bytes.data(), static_cast<std::streamsize>(bytes.size()));
      SCOPED_TRACE(entry.path().string());
      target(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
      ++inputs;
    }
  }
  return inputs;
}

TEST(FuzzRegression, EnvelopeAndPayloadDecoder) {
  EXPECT_GT(RunInputs("envelope", FuzzEnvelope), 0u);
}
TEST(FuzzRegression, SpecParserWithOverrides) { EXPECT_GT(RunInputs("spec", FuzzSpec), 0u); }
TEST(FuzzRegression, McapReader) { EXPECT_GT(RunInputs("mcap", FuzzMcap), 0u); }
TEST(FuzzRegression, ModelLoader) { EXPECT_GT(RunInputs("model", FuzzModel), 0u); }

}  // namespace
