#include <cstdlib>

#include "tests/support/process.h"

namespace direx::testing {

std::string binary(const std::string& name) {
  const char* dir = std::getenv("DIREX_BIN_DIR");
  return std::string(dir != nullptr ? dir : DIREX_DEFAULT_BIN_DIR) + "/" + name;
}

void clean_shared_memory() {
  // Its output is noise for the test log.
  [[maybe_unused]] const int rc = std::system("fastdds shm clean >/dev/null 2>&1");
}

}  // namespace direx::testing
