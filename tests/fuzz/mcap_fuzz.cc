// libFuzzer target: the MCAP reader (monitor/mcap_reader.h) on arbitrary file
// contents: the sequential scan (which must never throw on bad content) and
// the indexed read through the summary (which may throw std::runtime_error).
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "monitor/mcap_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // The reader opens a path: an in-memory file, rewritten for each input.
  static const int fd = memfd_create("mcap-fuzz", 0);
  static const std::string path = "/proc/self/fd/" + std::to_string(fd);
  if (fd < 0 || ftruncate(fd, 0) != 0 || pwrite(fd, data, size, 0) != static_cast<ssize_t>(size)) {
    __builtin_trap();
  }
  namespace mcap = direx::monitor::mcap;
  uint64_t messages = 0;
  auto count = [&](const mcap::Channel&, const mcap::Schema*, const mcap::MessageView&) {
    ++messages;
  };
  try {
    mcap::Reader reader(path);
    const mcap::ScanResult scan = reader.Scan(count);
    (void)scan;
  } catch (const std::runtime_error&) {
    // Not an MCAP file (the magic): a clean refusal.
  }
  try {
    mcap::Reader reader(path);
    if (reader.ReadSummary()) reader.ReadIndexed(count);
  } catch (const std::runtime_error&) {
  }
  return 0;
}
