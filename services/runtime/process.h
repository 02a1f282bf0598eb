// A child process: started with fork/exec, its stdout and stderr either
// collected in memory in the background (tests) or appended to a log file
// (the launcher), waited on with deadlines, and killed (SIGKILL) if its owner
// goes away while it still runs; if the owner dies without cleaning up
// (SIGKILL), the child gets SIGTERM (PR_SET_PDEATHSIG). Start children from a
// thread that lives as long as they should: the signal follows that thread.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace direx {

class Process {
 public:
  // `program` is a path; `args` excludes argv[0]. With a `log_path`, stdout
  // and stderr are appended to that file instead of being collected.
  // With `stdin_pipe`, the child's stdin is a pipe that close_stdin() (or
  // the owner's end) closes: the child reads EOF (ssh passes it on to the
  // remote command, deploy/launcher/remote.h); otherwise stdin is inherited.
  Process(const std::string& program, const std::vector<std::string>& args,
          const std::string& log_path = "", bool stdin_pipe = false);
  ~Process();
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  // Waits until stdout (or stderr) contains `text`; false at the deadline or
  // if the process exits first without printing it.
  bool wait_for_stdout(const std::string& text, std::chrono::milliseconds timeout);
  bool wait_for_stderr(const std::string& text, std::chrono::milliseconds timeout);

  void signal(int signal_number);
  void close_stdin();
  // Waits for the exit; returns the exit code (128 + signal if killed), or
  // nothing at the deadline.
  std::optional<int> wait_exit(std::chrono::milliseconds timeout);
  bool running();

  std::string stdout_text();
  std::string stderr_text();
  // Program, pid and output (or the last 20 lines of the log), for messages.
  std::string describe();
  // The last `lines` lines of the log file or of stderr.
  std::string tail(int lines);
  int pid() const { return pid_; }
  // User + system CPU time of the exited child (from wait4), or nothing
  // while it runs.
  std::optional<double> cpu_seconds();

 private:
  bool wait_for(const std::string* buffer, const std::string& text,
                std::chrono::milliseconds timeout);
  void reap(bool block);

  std::string program_;
  std::string log_path_;
  int pid_ = -1;
  int stdin_ = -1;  // our end of the child's stdin pipe, or -1
  std::thread out_thread_, err_thread_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::string out_, err_;
  bool out_closed_ = false, err_closed_ = false;
  std::optional<int> exit_code_;
  double cpu_seconds_ = 0;
};

}  // namespace direx
