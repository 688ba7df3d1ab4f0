#include "tests/testing/launch_testing.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"

namespace luxrl::testing {
namespace {

// A socket bound to address:port (port 0: any free one); -1 when it cannot.
int BoundSocket(const std::string& address, int port, int* bound_port) {
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  if (inet_pton(AF_INET, address.c_str(), &a.sin_addr) != 1 ||
      bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    close(fd);
    return -1;
  }
  socklen_t size = sizeof(a);
  if (getsockname(fd, reinterpret_cast<sockaddr*>(&a), &size) != 0) {
    close(fd);
    return -1;
  }
  if (bound_port != nullptr) *bound_port = ntohs(a.sin_port);
  return fd;
}

// Whether `path` runs as a program: an absolute path, or a name in PATH.
bool IsProgram(const std::string& path) {
  if (path.find('/') != std::string::npos)
    return access(path.c_str(), X_OK) == 0;
  const char* env_path = std::getenv("PATH");
  for (absl::string_view dir :
       absl::StrSplit(env_path == nullptr ? "" : env_path, ':')) {
    if (!dir.empty() &&
        access(absl::StrCat(dir, "/", path).c_str(), X_OK) == 0) {
      return true;
    }
  }
  return false;
}

}  // namespace

bool RequireShared() {
  const char* v = std::getenv("LUXRL_REQUIRE_SHARED");
  return v != nullptr && std::string(v) == "1";
}

std::optional<std::string> MissingRootOrPrograms(
    const std::vector<std::string>& programs) {
  if (geteuid() != 0) {
    return std::string("not root (the test runs its own daemons as root)");
  }
  std::vector<std::string> missing;
  for (const std::string& p : programs) {
    if (!IsProgram(p)) missing.push_back(p);
  }
  if (missing.empty()) return std::nullopt;
  return absl::StrCat("missing programs: ", absl::StrJoin(missing, ", "),
                      " (deploy/setup.sh installs them)");
}

int FreePort(const std::vector<std::string>& addresses) {
  for (int attempt = 0; attempt < 100; ++attempt) {
    int port = 0;
    const int first = BoundSocket(addresses.front(), 0, &port);
    if (first < 0) return 0;
    bool free_everywhere = true;
    for (size_t i = 1; i < addresses.size() && free_everywhere; ++i) {
      const int other = BoundSocket(addresses[i], port, nullptr);
      free_everywhere = other >= 0;
      if (other >= 0) close(other);
    }
    close(first);
    if (free_everywhere) return port;
  }
  return 0;
}

ProcessResult RunWithin(const std::vector<std::string>& argv, double seconds,
                        const std::vector<std::string>& env,
                        std::unique_ptr<Subprocess>* keep) {
  std::vector<std::string> timed = {"timeout", "-k", "5",
                                    absl::StrCat(seconds)};
  timed.insert(timed.end(), argv.begin(), argv.end());
  std::unique_ptr<Subprocess> process = Subprocess::Start(timed, env);
  if (process == nullptr) return ProcessResult{};
  ProcessResult r = process->Wait();
  if (keep != nullptr) *keep = std::move(process);
  EXPECT_TRUE(r.exit_code != 124 && r.exit_code != 137)
      << absl::StrJoin(argv, " ") << " did not finish within " << seconds
      << " s\n"
      << r;
  return r;
}

bool PollUntil(const std::function<bool()>& done, double seconds,
               double interval_seconds) {
  const auto deadline =
      std::chrono::steady_clock::now() +
      std::chrono::duration_cast<std::chrono::steady_clock::duration>(
          std::chrono::duration<double>(seconds));
  while (true) {
    if (done()) return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(
        std::chrono::duration<double>(interval_seconds));
  }
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::trunc);
  out << text;
  out.close();
  ASSERT_TRUE(out.good()) << "cannot write " << path;
}

int64_t CsvRows(const std::string& path) {
  int64_t lines = 0;
  for (absl::string_view line : absl::StrSplit(ReadText(path), '\n')) {
    if (!line.empty()) ++lines;
  }
  return lines > 0 ? lines - 1 : 0;
}

std::vector<FinalWeights> FinalWeightsIn(const std::string& log) {
  static const std::regex* const kLine = new std::regex(
      "rank ([0-9]+) final weights checksum ([0-9a-fA-Fx]+) at update "
      "([0-9]+)");
  std::vector<FinalWeights> all;
  for (absl::string_view line : absl::StrSplit(log, '\n')) {
    std::smatch m;
    const std::string text(line);
    if (!std::regex_search(text, m, *kLine)) continue;
    FinalWeights w;
    if (!absl::SimpleAtoi(m[1].str(), &w.rank) ||
        !absl::SimpleAtoi(m[3].str(), &w.update)) {
      continue;
    }
    w.checksum = m[2].str();
    all.push_back(w);
  }
  return all;
}

std::vector<FinalWeights> FinalWeightsOf(const std::string& path,
                                         size_t starts) {
  std::vector<FinalWeights> all = FinalWeightsIn(ReadText(path));
  EXPECT_EQ(all.size(), starts) << "final weights lines\n" << TailOf(path);
  all.resize(starts);
  return all;
}

namespace {

// "--- TITLE:" and the last `bytes` of `text`.
std::string TitledTail(const std::string& title, const std::string& text,
                       size_t bytes) {
  return absl::StrCat(
      "--- ", title, ":\n",
      text.size() > bytes ? text.substr(text.size() - bytes) : text);
}

}  // namespace

std::string TailOf(const std::string& path, size_t bytes) {
  return TitledTail(path, ReadText(path), bytes);
}

std::string EventsOf(const std::string& path, size_t bytes) {
  std::string events;
  for (absl::string_view line : absl::StrSplit(ReadText(path), '\n')) {
    if (line.empty() || absl::StartsWith(line, "update ")) continue;
    absl::StrAppend(&events, line, "\n");
  }
  return TitledTail(absl::StrCat(path, " (without update rows)"), events,
                    bytes);
}

int SignalRunProcesses(const std::string& folder, int signal) {
  int live = 0;
  std::error_code ignored;
  if (!std::filesystem::is_directory(folder, ignored)) return 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(folder, ignored)) {
    const std::string name = entry.path().filename().string();
    if (!absl::EndsWith(name, ".pid")) continue;
    const std::string base = name.substr(0, name.size() - 4);
    const std::string program = base.substr(0, base.find('-'));
    int pid = 0;
    if (!absl::SimpleAtoi(
            absl::StripAsciiWhitespace(ReadText(entry.path().string())),
            &pid) ||
        pid <= 1) {
      continue;
    }
    const std::string comm(absl::StripTrailingAsciiWhitespace(
        ReadText(absl::StrCat("/proc/", pid, "/comm"))));
    if (comm == program && kill(pid, signal) == 0) ++live;
  }
  return live;
}

std::vector<std::string> SmallFastRun(const std::string& repo_dir) {
  std::vector<std::string> args = {
      "--config", absl::StrCat(repo_dir, "/deploy/configs/small.textproto")};
  for (const char* setting :
       {"max_updates=0", "env.num_envs=2", "env.num_threads=1",
        "ppo.num_steps=8", "ppo.minibatch_size=16", "ppo.update_epochs=1",
        "model.stage_channels=4", "model.blocks_per_stage=1",
        "model.head_hidden=8", "model.critic_hidden=8", "actor.segment_steps=8",
        "actor.status_every_seconds=1", "torch_threads=1",
        "learner.weight_check_every_updates=2"}) {
    args.push_back("--set");
    args.push_back(setting);
  }
  return args;
}

}  // namespace luxrl::testing
