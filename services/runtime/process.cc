#include "services/runtime/process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <deque>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace direx {
namespace {

void drain(int fd, std::mutex& mutex, std::condition_variable& changed, std::string& buffer,
           bool& closed) {
  char chunk[4096];
  while (true) {
    const ssize_t n = read(fd, chunk, sizeof(chunk));
    if (n <= 0) break;
    std::lock_guard<std::mutex> lock(mutex);
    buffer.append(chunk, static_cast<size_t>(n));
    changed.notify_all();
  }
  close(fd);
  std::lock_guard<std::mutex> lock(mutex);
  closed = true;
  changed.notify_all();
}

}  // namespace

Process::Process(const std::string& program, const std::vector<std::string>& args,
                 const std::string& log_path, bool stdin_pipe)
    : program_(program), log_path_(log_path) {
  int out[2], err[2];
  int in[2] = {-1, -1};
  if (stdin_pipe && pipe2(in, O_CLOEXEC) != 0) throw std::runtime_error("pipe failed");
  if (!log_path.empty()) {
    const int fd = open(log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
    if (fd < 0) throw std::runtime_error("cannot open log file " + log_path);
    out[1] = fd;
    err[1] = fcntl(fd, F_DUPFD_CLOEXEC, 0);
    out[0] = err[0] = -1;
  } else if (pipe2(out, O_CLOEXEC) != 0 || pipe2(err, O_CLOEXEC) != 0) {
    throw std::runtime_error("pipe failed");
  }
  std::vector<std::string> argv_storage = {program};
  argv_storage.insert(argv_storage.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_storage) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t parent = getpid();
  // SIGINT and SIGTERM stay blocked from before the fork until the child has
  // reset their handlers: a stop sent at once (the launcher stopping a run
  // during start-up) would otherwise run the parent's handler in the child
  // and be lost, and the new program would never stop. Blocked, it waits and
  // then ends the child (default action) or reaches the program's own waiter.
  sigset_t stops, previous;
  sigemptyset(&stops);
  sigaddset(&stops, SIGINT);
  sigaddset(&stops, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stops, &previous);
  pid_ = fork();
  if (pid_ != 0) pthread_sigmask(SIG_SETMASK, &previous, nullptr);
  if (pid_ < 0) throw std::runtime_error("fork failed");
  if (pid_ == 0) {
    ::signal(SIGINT, SIG_DFL);
    ::signal(SIGTERM, SIG_DFL);
    // A child never outlives its owner, even one killed with SIGKILL: it gets
    // SIGTERM (a clean stop) when the thread that started it is gone.
    prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (getppid() != parent) _exit(1);
    if (in[0] >= 0) dup2(in[0], STDIN_FILENO);
    dup2(out[1], STDOUT_FILENO);
    dup2(err[1], STDERR_FILENO);
    // The test runner may block signals in its threads; the child must not inherit that.
    sigset_t none;
    sigemptyset(&none);
    sigprocmask(SIG_SETMASK, &none, nullptr);
    execv(program.c_str(), argv.data());
    _exit(127);
  }
  close(out[1]);
  close(err[1]);
  if (in[0] >= 0) {
    close(in[0]);
    stdin_ = in[1];
  }
  if (!log_path.empty()) {
    out_closed_ = err_closed_ = true;
    return;
  }
  out_thread_ = std::thread(drain, out[0], std::ref(mutex_), std::ref(changed_), std::ref(out_),
                            std::ref(out_closed_));
  err_thread_ = std::thread(drain, err[0], std::ref(mutex_), std::ref(changed_), std::ref(err_),
                            std::ref(err_closed_));
}

void Process::close_stdin() {
  if (stdin_ >= 0) close(stdin_);
  stdin_ = -1;
}

Process::~Process() {
  close_stdin();
  if (running()) {
    kill(pid_, SIGKILL);
    reap(true);
  }
  if (out_thread_.joinable()) out_thread_.join();
  if (err_thread_.joinable()) err_thread_.join();
}

bool Process::wait_for(const std::string* buffer, const std::string& text,
                       std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mutex_);
  const bool* closed = buffer == &out_ ? &out_closed_ : &err_closed_;
  changed_.wait_for(lock, timeout,
                    [&] { return buffer->find(text) != std::string::npos || *closed; });
  return buffer->find(text) != std::string::npos;
}

bool Process::wait_for_stdout(const std::string& text, std::chrono::milliseconds timeout) {
  return wait_for(&out_, text, timeout);
}

bool Process::wait_for_stderr(const std::string& text, std::chrono::milliseconds timeout) {
  return wait_for(&err_, text, timeout);
}

void Process::signal(int signal_number) {
  if (running()) kill(pid_, signal_number);
}

void Process::reap(bool block) {
  if (exit_code_) return;
  int status = 0;
  rusage usage{};
  const pid_t r = wait4(pid_, &status, block ? 0 : WNOHANG, &usage);
  if (r == pid_) {
    exit_code_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    cpu_seconds_ = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                   1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
  }
}

std::optional<double> Process::cpu_seconds() {
  reap(false);
  if (!exit_code_) return std::nullopt;
  return cpu_seconds_;
}

bool Process::running() {
  reap(false);
  return !exit_code_.has_value();
}

std::optional<int> Process::wait_exit(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (running()) {
    if (std::chrono::steady_clock::now() >= deadline) return std::nullopt;
    // Polling waitpid: there is no portable way to wait on a child with a timeout.
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  // Let the output threads collect the last bytes.
  std::unique_lock<std::mutex> lock(mutex_);
  changed_.wait_for(lock, std::chrono::seconds(2), [&] { return out_closed_ && err_closed_; });
  return exit_code_;
}

std::string Process::stdout_text() {
  std::lock_guard<std::mutex> lock(mutex_);
  return out_;
}

std::string Process::stderr_text() {
  std::lock_guard<std::mutex> lock(mutex_);
  return err_;
}

std::string Process::describe() {
  std::ostringstream s;
  s << program_ << " (pid " << pid_ << ")";
  if (!log_path_.empty()) {
    s << ", last lines of " << log_path_ << ":\n" << tail(20);
  } else {
    s << "\n--- stdout ---\n" << stdout_text() << "\n--- stderr ---\n" << stderr_text();
  }
  return s.str();
}

std::string Process::tail(int lines) {
  std::deque<std::string> last;
  std::string line;
  if (!log_path_.empty()) {
    std::ifstream in(log_path_);
    while (std::getline(in, line)) {
      last.push_back(line);
      if (static_cast<int>(last.size()) > lines) last.pop_front();
    }
  } else {
    std::istringstream in(stderr_text());
    while (std::getline(in, line)) {
      last.push_back(line);
      if (static_cast<int>(last.size()) > lines) last.pop_front();
    }
  }
  std::string out;
  for (const auto& l : last) out += l + "\n";
  return out;
}

}  // namespace direx
