// Running the project's binaries from tests: a child process with its stdout
// and stderr captured, a wait for a line it prints, signals and exit status.
// A thread drains the output all along: a child that prints more than a pipe
// holds (a sanitizer's reports) must never block while the test waits on
// something else.
#ifndef DEPTH_TESTS_SUPPORT_SUBPROCESS_H_
#define DEPTH_TESTS_SUPPORT_SUBPROCESS_H_

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <regex>
#include <string>
#include <thread>
#include <vector>

namespace depth::testing {

class Subprocess {
 public:
  // Starts `argv[0]` with the given arguments; output goes to a pipe.
  explicit Subprocess(const std::vector<std::string>& argv) {
    int fds[2];
    if (pipe(fds) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(fds[1], STDOUT_FILENO);
      dup2(fds[1], STDERR_FILENO);
      close(fds[0]);
      close(fds[1]);
      std::vector<char*> args;
      for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
    close(fds[1]);
    out_fd_ = fds[0];
    reader_ = std::thread([this] { Drain(); });
  }

  ~Subprocess() {
    if (pid_ > 0 && !exit_status_) {
      kill(pid_, SIGKILL);
      Wait();
    }
    if (reader_.joinable()) reader_.join();
    if (out_fd_ >= 0) close(out_fd_);
  }

  bool started() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }

  // Waits until `pattern` matches a line of the output; returns its first
  // group (or the whole match), or nullopt on timeout or end of output.
  std::optional<std::string> WaitForLine(const std::string& pattern, std::chrono::seconds timeout) {
    const std::regex re(pattern);
    const auto end = std::chrono::steady_clock::now() + timeout;
    std::unique_lock<std::mutex> lock(mu_);
    while (true) {
      size_t newline;
      while ((newline = buffer_.find('\n', scanned_)) != std::string::npos) {
        const std::string line = buffer_.substr(scanned_, newline - scanned_);
        scanned_ = newline + 1;
        std::smatch m;
        if (std::regex_search(line, m, re)) return m.size() > 1 ? m[1].str() : m[0].str();
      }
      if (output_ended_) return std::nullopt;
      if (grew_.wait_until(lock, end) == std::cv_status::timeout) return std::nullopt;
    }
  }

  void Signal(int signal_number) { kill(pid_, signal_number); }

  // Waits for the exit and the end of the output; returns the exit code (128
  // + signal when killed).
  int Wait() {
    if (!exit_status_) {
      int status = 0;
      waitpid(pid_, &status, 0);
      exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      if (reader_.joinable()) reader_.join();
    }
    return *exit_status_;
  }

  // Everything printed so far.
  std::string output() const {
    std::lock_guard<std::mutex> lock(mu_);
    return buffer_;
  }

 private:
  // Appends the child's output to buffer_ until the pipe closes.
  void Drain() {
    char chunk[4096];
    while (true) {
      const ssize_t n = read(out_fd_, chunk, sizeof(chunk));
      if (n < 0 && errno == EINTR) continue;
      std::lock_guard<std::mutex> lock(mu_);
      if (n <= 0) {
        output_ended_ = true;
        grew_.notify_all();
        return;
      }
      buffer_.append(chunk, size_t(n));
      grew_.notify_all();
    }
  }

  pid_t pid_ = -1;
  int out_fd_ = -1;
  mutable std::mutex mu_;
  std::condition_variable grew_;
  std::string buffer_;            // guarded by mu_
  size_t scanned_ = 0;            // guarded by mu_
  bool output_ended_ = false;     // guarded by mu_
  std::optional<int> exit_status_;
  std::thread reader_;
};

}  // namespace depth::testing

#endif  // DEPTH_TESTS_SUPPORT_SUBPROCESS_H_
