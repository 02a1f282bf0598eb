#include "services/runtime/shm_clean.h"

#include <sys/stat.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <system_error>

namespace direx {
namespace {

namespace fs = std::filesystem;

bool is_fastdds_file(const std::string& name) {
  return name.rfind("fastrtps_", 0) == 0 || name.rfind("sem.fastrtps_", 0) == 0;
}

// The segment or port a file belongs to: its mutex ("sem.<base>_mutex") and
// lock files ("<base>_el", "<base>_sl") go with it.
std::string base_of(std::string name) {
  if (name.rfind("sem.", 0) == 0) name = name.substr(4);
  for (const char* suffix : {"_mutex", "_el", "_sl"}) {
    const std::string s(suffix);
    if (name.size() > s.size() && name.compare(name.size() - s.size(), s.size(), s) == 0) {
      return name.substr(0, name.size() - s.size());
    }
  }
  return name;
}

// Every path under `dir` that a live process maps or holds open.
std::set<std::string> paths_in_use(const std::string& dir) {
  std::set<std::string> used;
  std::error_code ec;
  const std::string prefix = fs::weakly_canonical(dir, ec).string() + "/";
  for (const auto& proc : fs::directory_iterator("/proc", ec)) {
    const std::string pid = proc.path().filename().string();
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    std::ifstream maps(proc.path() / "maps");
    std::string line;
    while (std::getline(maps, line)) {
      const size_t at = line.find(prefix);
      if (at == std::string::npos) continue;
      std::string path = line.substr(at);
      const size_t deleted = path.find(" (deleted)");
      if (deleted != std::string::npos) path.resize(deleted);
      used.insert(path);
    }
    std::error_code fd_ec;
    for (const auto& fd : fs::directory_iterator(proc.path() / "fd", fd_ec)) {
      std::error_code link_ec;
      const std::string target = fs::read_symlink(fd.path(), link_ec).string();
      if (!link_ec && target.rfind(prefix, 0) == 0) used.insert(target);
    }
  }
  return used;
}

}  // namespace

ShmCleanResult clean_stale_shared_memory(const std::string& dir, std::chrono::seconds min_age) {
  ShmCleanResult result;
  std::error_code ec;
  const std::string base = fs::weakly_canonical(dir, ec).string();
  if (ec || !fs::is_directory(base, ec)) return result;
  std::set<std::string> used, used_bases;
  bool scanned = false;
  const auto now = std::chrono::system_clock::now();
  for (const auto& entry : fs::directory_iterator(base, ec)) {
    const std::string name = entry.path().filename().string();
    if (!is_fastdds_file(name)) continue;
    struct stat st {};
    if (::lstat(entry.path().c_str(), &st) != 0 || !S_ISREG(st.st_mode) || st.st_uid != ::geteuid())
      continue;
    const auto changed = std::chrono::system_clock::from_time_t(st.st_mtime);
    if (now - changed < min_age) continue;
    if (!scanned) {
      used = paths_in_use(base);
      for (const std::string& path : used)
        used_bases.insert(base_of(fs::path(path).filename().string()));
      scanned = true;
    }
    // A file whose segment or port some process uses stays, even if that
    // process does not hold this file (a port's mutex, a lock file).
    if (used.count(entry.path().string()) != 0 || used_bases.count(base_of(name)) != 0) {
      ++result.in_use;
      continue;
    }
    std::error_code remove_ec;
    if (fs::remove(entry.path(), remove_ec)) ++result.removed;
  }
  return result;
}

}  // namespace direx
