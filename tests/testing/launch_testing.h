// Helpers of the tests that start a training run through a launcher across
// "machines" of this one (tests/ssh_launch_test.cc: deploy/launch.sh hosts
// over an sshd of the test's own; tests/slurm_test.cc:
// deploy/slurm/luxrl.sbatch on a Slurm cluster of the test's own):
// shared-infrastructure checks, free ports, runs of tools with a time limit,
// the learner's files, and killing what a failed test left running.
#ifndef LUXRL_TESTS_TESTING_LAUNCH_TESTING_H_
#define LUXRL_TESTS_TESTING_LAUNCH_TESTING_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "tests/testing/subprocess.h"

namespace luxrl::testing {

// Whether the environment says that shared infrastructure (sshd, Slurm) must
// be there (LUXRL_REQUIRE_SHARED=1, as CI sets it): then a test that cannot
// start it fails instead of skipping.
bool RequireShared();

// Skips the running test with `message`, or fails it under RequireShared().
// A macro: GTEST_SKIP and FAIL return from the test body.
#define LUXRL_SKIP_UNLESS_REQUIRED(message)               \
  do {                                                    \
    if (::luxrl::testing::RequireShared()) {              \
      FAIL() << (message)                                 \
             << " (LUXRL_REQUIRE_SHARED=1: failing, not " \
                "skipping)";                              \
    }                                                     \
    GTEST_SKIP() << (message);                            \
  } while (0)

// Why the test cannot run as root with `programs` (absolute paths or names
// looked up in PATH); nullopt when it can.
std::optional<std::string> MissingRootOrPrograms(
    const std::vector<std::string>& programs);

// A TCP port that was free on every one of `addresses` a moment ago (bound
// with port 0 on the first, then checked on the others). A daemon that must
// be given a number can still lose it to another process: retry then.
int FreePort(const std::vector<std::string>& addresses = {"127.0.0.1"});

// Runs argv under coreutils' `timeout` (SIGTERM after `seconds`, SIGKILL 5 s
// later); adds a failure, naming the command, when it ran out of time. The
// process group of the command (what it left running in the background) is
// killed when it ends, or, with `keep`, when *keep goes away.
ProcessResult RunWithin(const std::vector<std::string>& argv, double seconds,
                        const std::vector<std::string>& env = {},
                        std::unique_ptr<Subprocess>* keep = nullptr);

// Polls `done` every `interval_seconds` until it holds (true) or `seconds`
// passed (false).
bool PollUntil(const std::function<bool()>& done, double seconds,
               double interval_seconds = 0.2);

std::string ReadText(const std::string& path);
void WriteText(const std::string& path, const std::string& text);

// The data rows of a CSV file with a header line (0 when it is missing).
int64_t CsvRows(const std::string& path);

// A learner rank's lines "learner: rank R final weights checksum HEX at
// update N", one per run of the rank, in log order.
struct FinalWeights {
  int rank = -1;
  std::string checksum;
  int64_t update = -1;
};
std::vector<FinalWeights> FinalWeightsIn(const std::string& log);

// The final-weights lines of the learner log at `path`, one per start of the
// rank: a failure (showing the log's end) when there are not `starts`, which
// are then padded with rank -1.
std::vector<FinalWeights> FinalWeightsOf(const std::string& path,
                                         size_t starts);

// "--- PATH:" and the last `bytes` of the file, for failure messages.
std::string TailOf(const std::string& path, size_t bytes = 3000);

// "--- PATH (without update rows):" and the last `bytes` of the learner log's
// other lines (starts, errors, exits), for failure messages about events
// that the update rows of a long log would push out of TailOf.
std::string EventsOf(const std::string& path, size_t bytes = 3000);

// The processes named in the pid files `folder`/*.pid that still run the
// program the file's name says (league_server.pid, learner-1.pid,
// actor-0.pid: see deploy/launch.sh's live_pid): how many there are, after
// sending each `signal` unless it is 0. SIGKILL makes sure that a failed
// test leaves nothing of the run behind.
int SignalRunProcesses(const std::string& folder, int signal);

// A small, fast run of `repo_dir`/deploy/configs/small.textproto for a
// loaded 2-core machine: --config and the --set overrides (tiny network,
// short rollouts, a weight check every 2 updates, no update limit).
std::vector<std::string> SmallFastRun(const std::string& repo_dir);

}  // namespace luxrl::testing

#endif  // LUXRL_TESTS_TESTING_LAUNCH_TESTING_H_
