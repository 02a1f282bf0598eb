// Stale Fast DDS shared-memory files are removed; files a live process maps or
// holds open, fresh files and other files are kept.
#include "services/runtime/shm_clean.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <sys/time.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

namespace direx {
namespace {

namespace fs = std::filesystem;

fs::path Make(const fs::path& dir, const std::string& name, bool old) {
  const fs::path p = dir / name;
  std::ofstream(p) << std::string(4096, 'x');
  if (old) {
    const struct timeval times[2] = {{1000, 0}, {1000, 0}};
    EXPECT_EQ(::utimes(p.c_str(), times), 0);
  }
  return p;
}

TEST(ShmClean, RemovesOnlyOldFastDdsFilesThatNoProcessUses) {
  const fs::path dir = fs::temp_directory_path() / ("direx_shm_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path stale_port = Make(dir, "fastrtps_port17410", true);
  const fs::path stale_sem = Make(dir, "sem.fastrtps_port17410_mutex", true);
  const fs::path mapped = Make(dir, "fastrtps_0123456789abcdef", true);
  const fs::path mapped_lock = Make(dir, "fastrtps_0123456789abcdef_el", true);  // its lock file
  const fs::path open = Make(dir, "fastrtps_port17411_el", true);
  const fs::path fresh = Make(dir, "fastrtps_port17412", false);
  const fs::path other = Make(dir, "not_fastdds", true);

  const int map_fd = ::open(mapped.c_str(), O_RDWR);
  ASSERT_GE(map_fd, 0);
  void* map = ::mmap(nullptr, 4096, PROT_READ, MAP_SHARED, map_fd, 0);
  ASSERT_NE(map, MAP_FAILED);
  ::close(map_fd);                                     // mapped, no longer open
  const int open_fd = ::open(open.c_str(), O_RDONLY);  // open, not mapped
  ASSERT_GE(open_fd, 0);

  const ShmCleanResult r = clean_stale_shared_memory(dir.string());
  EXPECT_EQ(r.removed, 2);
  EXPECT_EQ(r.in_use, 3);
  EXPECT_FALSE(fs::exists(stale_port));
  EXPECT_FALSE(fs::exists(stale_sem));
  EXPECT_TRUE(fs::exists(mapped));
  EXPECT_TRUE(fs::exists(mapped_lock)) << "its segment is in use";
  EXPECT_TRUE(fs::exists(open));
  EXPECT_TRUE(fs::exists(fresh));
  EXPECT_TRUE(fs::exists(other));

  ::munmap(map, 4096);
  ::close(open_fd);
  EXPECT_EQ(clean_stale_shared_memory(dir.string()).removed, 3) << "unused now";
  fs::remove_all(dir);
}

}  // namespace
}  // namespace direx
