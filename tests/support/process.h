// A child process for multi-process tests: started with fork/exec, its stdout
// and stderr collected in the background, waited on with deadlines, and
// killed (SIGKILL) if a test ends while it still runs.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace direx::testing {

class Process {
 public:
  // `program` is a path; `args` excludes argv[0].
  Process(const std::string& program, const std::vector<std::string>& args);
  ~Process();
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  // Waits until stdout (or stderr) contains `text`; false at the deadline or
  // if the process exits first without printing it.
  bool wait_for_stdout(const std::string& text, std::chrono::milliseconds timeout);
  bool wait_for_stderr(const std::string& text, std::chrono::milliseconds timeout);

  void signal(int signal_number);
  // Waits for the exit; returns the exit code (128 + signal if killed), or
  // nothing at the deadline.
  std::optional<int> wait_exit(std::chrono::milliseconds timeout);
  bool running();

  std::string stdout_text();
  std::string stderr_text();
  // Last lines of stderr, for failure messages.
  std::string describe();
  int pid() const { return pid_; }

 private:
  bool wait_for(const std::string* buffer, const std::string& text, std::chrono::milliseconds timeout);
  void reap(bool block);

  std::string program_;
  int pid_ = -1;
  std::thread out_thread_, err_thread_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::string out_, err_;
  bool out_closed_ = false, err_closed_ = false;
  std::optional<int> exit_code_;
};

// Path of a direx binary in the build tree (DIREX_BIN_DIR is set by CTest).
std::string binary(const std::string& name);

// Runs `fastdds shm clean` (removes shared-memory leftovers of killed participants).
void clean_shared_memory();

}  // namespace direx::testing
