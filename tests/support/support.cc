#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>

#include "tests/support/domain.h"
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

int unique_domain_id() {
  static const int id = [] {
    const std::string dir = "/tmp/direx-test-domains";
    mkdir(dir.c_str(), 0777);
    for (int candidate = 1; candidate <= 101; ++candidate) {
      const std::string path = dir + "/" + std::to_string(candidate) + ".lock";
      const int fd = open(path.c_str(), O_CREAT | O_RDWR | O_CLOEXEC, 0666);
      if (fd < 0) continue;
      // Held (the descriptor stays open) until this process exits.
      if (flock(fd, LOCK_EX | LOCK_NB) == 0) return candidate;
      close(fd);
    }
    std::fprintf(stderr, "unique_domain_id: every DDS domain id 1..101 is taken\n");
    std::abort();
  }();
  return id;
}

}  // namespace direx::testing
