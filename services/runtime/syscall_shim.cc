// A cached gettid for Fast DDS.
//
// Debian builds Fast DDS 2.9 without NDEBUG, so its asserts stay in. Several
// of them, on the hot receive path (WriterProxy: "the reader's mutex is held by
// this thread"), call syscall(SYS_gettid) for every DATA and HEARTBEAT
// submessage. On a paravirtualised VM a system call costs about 1 us, and a
// profile of a reader at 28 k samples/s put 72 % of its CPU there
// (docs/runtime.md, "Receive cost").
//
// This file defines `syscall` in the executable. The dynamic linker resolves
// libfastrtps's (and libstdc++'s) calls to it before libc's, so the thread id
// is answered from a per-thread cache and every other call is forwarded to the
// real `syscall` unchanged. A thread id never changes during a thread's life,
// except in the child of fork(), which gets a new one: a fork handler bumps a
// generation number that invalidates the cache. Nothing else is affected: libc
// calls its own syscall wrapper internally, not through this symbol.
#include "services/runtime/syscall_shim.h"

#include <dlfcn.h>
#include <pthread.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <cstdarg>

namespace direx {
namespace {

using SyscallFn = long (*)(long, ...);

SyscallFn RealSyscall() {
  static const SyscallFn fn = reinterpret_cast<SyscallFn>(dlsym(RTLD_NEXT, "syscall"));
  return fn;
}

std::atomic<unsigned> g_fork_generation{1};

void OnForkChild() { g_fork_generation.fetch_add(1, std::memory_order_relaxed); }

struct CachedTid {
  unsigned generation = 0;  // 0 never matches: the first call asks the kernel
  long tid = 0;
};
thread_local CachedTid t_cached_tid;

// Resolve the real syscall and install the fork handler before main, so
// neither happens for the first time inside a Fast DDS thread.
const bool g_installed = [] {
  RealSyscall();
  pthread_atfork(nullptr, nullptr, OnForkChild);
  return true;
}();

}  // namespace

bool SyscallShimActive() { return g_installed && RealSyscall() != nullptr; }

}  // namespace direx

extern "C" long syscall(long number, ...) noexcept {
  if (number == SYS_gettid) {
    auto& cached = direx::t_cached_tid;
    const unsigned generation = direx::g_fork_generation.load(std::memory_order_relaxed);
    if (cached.generation != generation) {
      cached.tid = direx::RealSyscall()(SYS_gettid);
      cached.generation = generation;
    }
    return cached.tid;
  }
  // The kernel takes at most six arguments; like libc's own wrapper, pass six.
  va_list ap;
  va_start(ap, number);
  long a[6];
  for (long& x : a) x = va_arg(ap, long);
  va_end(ap);
  return direx::RealSyscall()(number, a[0], a[1], a[2], a[3], a[4], a[5]);
}
