// Stale Fast DDS shared memory: the segments, port files and semaphores that
// participants killed with SIGKILL leave in /dev/shm (12-15 per domain after a
// kill -9 of a run, and `fastdds shm clean` keeps the ones without a lock file).
//
// A file is stale when it is a Fast DDS file (fastrtps_*, sem.fastrtps_*), is
// owned by this user, was last changed more than `min_age` ago (a participant
// that is starting has not mapped its files yet), and no live process maps it
// or holds it open (/proc/*/maps, /proc/*/fd), nor any file of its segment or
// port (its "sem.<name>_mutex", "<name>_el", "<name>_sl"). A participant of any run keeps
// its files mapped while it lives, so parallel runs are safe. The launcher
// cleans at start (deploy/launcher/launcher.cc).
#pragma once

#include <chrono>
#include <string>

namespace direx {

struct ShmCleanResult {
  int removed = 0;  // stale files removed
  int in_use = 0;   // Fast DDS files some live process maps or holds open
};

ShmCleanResult clean_stale_shared_memory(const std::string& dir = "/dev/shm",
                                         std::chrono::seconds min_age = std::chrono::seconds(10));

}  // namespace direx
