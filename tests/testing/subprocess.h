// Child processes for the tests of the tools and scripts (tests/): start a
// program, read its output as it comes, signal it, wait for it. Every child
// runs in a process group of its own, gets SIGKILL when the test process
// dies (PR_SET_PDEATHSIG), and is killed with its whole group and reaped
// when its Subprocess goes away, so no test leaves processes behind: also
// not a daemon a script started in the background (it stays in the group).
//
// Thread-safety: one thread per Subprocess.
#ifndef LUXRL_TESTS_TESTING_SUBPROCESS_H_
#define LUXRL_TESTS_TESTING_SUBPROCESS_H_

#include <sys/types.h>

#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

namespace luxrl::testing {

struct ProcessResult {
  int exit_code = -1;  // -1 when killed by a signal
  int signal = 0;      // the signal that killed it, else 0
  std::string out;
  std::string err;
};

std::ostream& operator<<(std::ostream& os, const ProcessResult& r);

class Subprocess {
 public:
  // Starts argv[0] (looked up in PATH) with the test's environment plus
  // `env` ("NAME=VALUE", replacing variables of the same name), stdin from
  // /dev/null and stdout/stderr to pipes. Returns once the program runs
  // (after its exec); fails the test and returns nullptr when it cannot.
  static std::unique_ptr<Subprocess> Start(
      const std::vector<std::string>& argv,
      const std::vector<std::string>& env = {});

  // Kills the process group if the child still runs, and reaps the child.
  ~Subprocess();
  Subprocess(const Subprocess&) = delete;
  Subprocess& operator=(const Subprocess&) = delete;

  pid_t pid() const { return pid_; }

  // Reads output until a line of stdout containing `text` arrived (returns
  // that line) or both pipes closed (nullopt). What was read stays in the
  // result of Wait().
  std::optional<std::string> ReadStdoutUntil(std::string_view text);

  // Sends `signal` to the child (not its group).
  void Signal(int signal);

  // Whether the child still runs (false once it exited; it is then reaped
  // and Wait() only collects the rest of its output).
  bool Running();

  // Reads both pipes to their end, then waits for the child to exit.
  ProcessResult Wait();

 private:
  Subprocess(pid_t pid, int out_fd, int err_fd)
      : pid_(pid), out_fd_(out_fd), err_fd_(err_fd) {}
  // Reads what is available from the open pipes, waiting for some; false
  // once both are closed.
  bool Pump();

  // Records how a reaped child ended.
  void SetExitStatus(int status);

  pid_t pid_;
  int out_fd_;
  int err_fd_;
  bool reaped_ = false;
  size_t line_start_ = 0;  // start of the first stdout line not yet searched
  ProcessResult result_;
};

// Runs argv to its end (see Subprocess::Start).
ProcessResult RunProcess(const std::vector<std::string>& argv,
                         const std::vector<std::string>& env = {});

}  // namespace luxrl::testing

#endif  // LUXRL_TESTS_TESTING_SUBPROCESS_H_
