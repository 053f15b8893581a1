// Running the project's binaries from tests: a child process with its stdout
// and stderr captured, a wait for a line it prints, signals and exit status.
#ifndef DEPTH_TESTS_SUPPORT_SUBPROCESS_H_
#define DEPTH_TESTS_SUPPORT_SUBPROCESS_H_

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <optional>
#include <regex>
#include <string>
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
  }

  ~Subprocess() {
    if (pid_ > 0 && !exit_status_) {
      kill(pid_, SIGKILL);
      Wait();
    }
    if (out_fd_ >= 0) close(out_fd_);
  }

  bool started() const { return pid_ > 0; }
  pid_t pid() const { return pid_; }

  // Reads output until `pattern` matches a line; returns its first group (or
  // the whole match), or nullopt on timeout or end of output.
  std::optional<std::string> WaitForLine(const std::string& pattern, std::chrono::seconds timeout) {
    const std::regex re(pattern);
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      size_t newline;
      while ((newline = buffer_.find('\n', scanned_)) != std::string::npos) {
        const std::string line = buffer_.substr(scanned_, newline - scanned_);
        scanned_ = newline + 1;
        std::smatch m;
        if (std::regex_search(line, m, re)) return m.size() > 1 ? m[1].str() : m[0].str();
      }
      if (!ReadSome(100)) return std::nullopt;
    }
    return std::nullopt;
  }

  void Signal(int signal_number) { kill(pid_, signal_number); }

  // Waits for the exit; returns the exit code (128 + signal when killed).
  int Wait() {
    if (!exit_status_) {
      int status = 0;
      waitpid(pid_, &status, 0);
      exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      while (ReadSome(0)) {
      }
    }
    return *exit_status_;
  }

  // Everything printed so far.
  const std::string& output() const { return buffer_; }

 private:
  // False at end of output.
  bool ReadSome(int timeout_ms) {
    pollfd p{out_fd_, POLLIN, 0};
    if (poll(&p, 1, timeout_ms) <= 0) return timeout_ms > 0;
    char chunk[4096];
    const ssize_t n = read(out_fd_, chunk, sizeof(chunk));
    if (n <= 0) return false;
    buffer_.append(chunk, size_t(n));
    return true;
  }

  pid_t pid_ = -1;
  int out_fd_ = -1;
  std::string buffer_;
  size_t scanned_ = 0;
  std::optional<int> exit_status_;
};

}  // namespace depth::testing

#endif  // DEPTH_TESTS_SUPPORT_SUBPROCESS_H_
