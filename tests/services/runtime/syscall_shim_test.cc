// The gettid cache (services/runtime/syscall_shim.cc) must answer exactly what
// the kernel would, in every thread and after fork, and forward every other
// system call unchanged, errno included.
#include "services/runtime/syscall_shim.h"

#include <dlfcn.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <set>
#include <thread>
#include <vector>

namespace direx {
namespace {

TEST(SyscallShim, InterposesLibcForSharedLibraries) {
  ASSERT_TRUE(SyscallShimActive());
  // The global scope is what libfastrtps's calls resolve against.
  void* global = dlsym(RTLD_DEFAULT, "syscall");
  void* libc_handle = dlopen("libc.so.6", RTLD_NOW | RTLD_NOLOAD);
  ASSERT_NE(libc_handle, nullptr);
  void* from_libc = dlsym(libc_handle, "syscall");
  dlclose(libc_handle);
  ASSERT_NE(global, nullptr);
  ASSERT_NE(from_libc, nullptr);
  EXPECT_NE(global, from_libc) << "the executable does not export its syscall";
}

TEST(SyscallShim, ThreadIdMatchesTheKernelInEveryThread) {
  // gettid() is glibc's own wrapper: it does not go through the shim.
  EXPECT_EQ(syscall(SYS_gettid), gettid());
  EXPECT_EQ(syscall(SYS_gettid), gettid());  // cached now
  std::vector<long> seen(6);
  std::vector<char> ok(6);  // not vector<bool>: threads write neighbouring bits
  std::vector<std::thread> threads;
  for (size_t i = 0; i < seen.size(); ++i) {
    threads.emplace_back([&, i] {
      seen[i] = syscall(SYS_gettid);
      ok[i] = seen[i] == gettid() && syscall(SYS_gettid) == seen[i];
    });
  }
  for (auto& t : threads) t.join();
  std::set<long> distinct(seen.begin(), seen.end());
  distinct.insert(gettid());
  EXPECT_EQ(distinct.size(), seen.size() + 1);
  for (size_t i = 0; i < ok.size(); ++i) EXPECT_TRUE(ok[i]) << "thread " << i;
}

TEST(SyscallShim, ForkedChildSeesItsOwnThreadId) {
  const long parent_tid = syscall(SYS_gettid);  // warm the cache before fork
  ASSERT_EQ(parent_tid, gettid());
  const pid_t child = fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    // The child's only thread has tid == pid.
    _exit(syscall(SYS_gettid) == getpid() && syscall(SYS_gettid) != parent_tid ? 0 : 1);
  }
  int status = 0;
  ASSERT_EQ(waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "the child got its parent's cached thread id";
  EXPECT_EQ(syscall(SYS_gettid), parent_tid);
}

TEST(SyscallShim, ForwardsOtherCallsAndErrno) {
  EXPECT_EQ(syscall(SYS_getpid), getpid());
  errno = 0;
  EXPECT_EQ(syscall(SYS_close, -1), -1);
  EXPECT_EQ(errno, EBADF);
  int fds[2];
  ASSERT_EQ(pipe(fds), 0);
  const char message[] = "through the shim";
  EXPECT_EQ(syscall(SYS_write, fds[1], message, sizeof message), static_cast<long>(sizeof message));
  char back[sizeof message] = {};
  ASSERT_EQ(read(fds[0], back, sizeof back), static_cast<ssize_t>(sizeof back));
  EXPECT_STREQ(back, message);
  close(fds[0]);
  close(fds[1]);
  // Six arguments: pread64(fd, buf, count, offset) through a file.
  char path[] = "/tmp/direx_shim_XXXXXX";
  const int fd = mkstemp(path);
  ASSERT_GE(fd, 0);
  ASSERT_EQ(write(fd, "0123456789", 10), 10);
  char four[5] = {};
  EXPECT_EQ(syscall(SYS_pread64, fd, four, 4, 3L, 0L, 0L), 4);
  EXPECT_STREQ(four, "3456");
  close(fd);
  unlink(path);
}

}  // namespace
}  // namespace direx
