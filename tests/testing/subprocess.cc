#include "tests/testing/subprocess.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <set>

#include "gtest/gtest.h"

extern char** environ;

namespace luxrl::testing {

std::ostream& operator<<(std::ostream& os, const ProcessResult& r) {
  os << "exit " << r.exit_code;
  if (r.signal != 0) os << " (signal " << r.signal << ")";
  return os << "\n--- stdout:\n" << r.out << "--- stderr:\n" << r.err;
}

std::unique_ptr<Subprocess> Subprocess::Start(
    const std::vector<std::string>& argv, const std::vector<std::string>& env) {
  if (argv.empty()) {
    ADD_FAILURE() << "Subprocess::Start: no program";
    return nullptr;
  }
  // Everything the child uses is made before fork(): after it, the child
  // (of a possibly multi-threaded test) only makes async-signal-safe calls.
  std::set<std::string> replaced;
  for (const std::string& entry : env) {
    replaced.insert(entry.substr(0, entry.find('=')));
  }
  std::vector<std::string> environment;
  for (char** e = environ; *e != nullptr; ++e) {
    const std::string entry = *e;
    if (replaced.count(entry.substr(0, entry.find('='))) == 0) {
      environment.push_back(entry);
    }
  }
  environment.insert(environment.end(), env.begin(), env.end());
  std::vector<char*> args, envp;
  for (const std::string& a : argv)
    args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  for (const std::string& e : environment) {
    envp.push_back(const_cast<char*>(e.c_str()));
  }
  envp.push_back(nullptr);
  // `exec_done` closes when exec succeeds (it is close-on-exec) and carries
  // errno when it fails, so Start returns only once the program runs.
  int out[2], err[2], exec_done[2];
  if (pipe2(out, O_CLOEXEC) != 0 || pipe2(err, O_CLOEXEC) != 0 ||
      pipe2(exec_done, O_CLOEXEC) != 0) {
    ADD_FAILURE() << "pipe2: " << std::strerror(errno);
    return nullptr;
  }
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    ADD_FAILURE() << "fork: " << std::strerror(errno);
    return nullptr;
  }
  if (pid == 0) {
    setpgid(0, 0);
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(127);  // the test died before prctl
    const int null_fd = open("/dev/null", O_RDONLY);
    if (null_fd < 0 || dup2(null_fd, 0) < 0 || dup2(out[1], 1) < 0 ||
        dup2(err[1], 2) < 0) {
      _exit(127);
    }
    execvpe(args[0], args.data(), envp.data());
    const int error = errno;
    (void)!write(exec_done[1], &error, sizeof(error));
    _exit(127);
  }
  // Also here, so the group exists before the parent may signal it.
  setpgid(pid, pid);
  close(out[1]);
  close(err[1]);
  close(exec_done[1]);
  auto process =
      std::unique_ptr<Subprocess>(new Subprocess(pid, out[0], err[0]));
  int error = 0;
  ssize_t got;
  while ((got = read(exec_done[0], &error, sizeof(error))) < 0 &&
         errno == EINTR) {
  }
  close(exec_done[0]);
  if (got != 0) {
    ADD_FAILURE() << "cannot run " << argv[0] << ": " << std::strerror(error);
    return nullptr;  // the destructor reaps the child
  }
  return process;
}

Subprocess::~Subprocess() {
  // The group outlives the child while a background process of it runs, so
  // its id is not reused: this kills only what the child left behind.
  kill(-pid_, SIGKILL);
  if (!reaped_) {
    int status = 0;
    while (waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
    }
  }
  if (out_fd_ >= 0) close(out_fd_);
  if (err_fd_ >= 0) close(err_fd_);
}

bool Subprocess::Pump() {
  pollfd fds[2];
  int* owners[2];
  int n = 0;
  for (int* fd : {&out_fd_, &err_fd_}) {
    if (*fd < 0) continue;
    fds[n] = {*fd, POLLIN, 0};
    owners[n++] = fd;
  }
  if (n == 0) return false;
  if (poll(fds, n, -1) < 0) {
    if (errno == EINTR) return true;
    ADD_FAILURE() << "poll: " << std::strerror(errno);
    return false;
  }
  for (int i = 0; i < n; ++i) {
    if (fds[i].revents == 0) continue;
    char buffer[4096];
    const ssize_t got = read(*owners[i], buffer, sizeof(buffer));
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) {
      close(*owners[i]);
      *owners[i] = -1;
      continue;
    }
    (owners[i] == &out_fd_ ? result_.out : result_.err)
        .append(buffer, static_cast<size_t>(got));
  }
  return true;
}

std::optional<std::string> Subprocess::ReadStdoutUntil(std::string_view text) {
  while (true) {
    size_t end;
    while ((end = result_.out.find('\n', line_start_)) != std::string::npos) {
      std::string line = result_.out.substr(line_start_, end - line_start_);
      line_start_ = end + 1;
      if (line.find(text) != std::string::npos) return line;
    }
    if (!Pump()) return std::nullopt;
  }
}

void Subprocess::Signal(int signal) {
  if (!reaped_) kill(pid_, signal);
}

void Subprocess::SetExitStatus(int status) {
  reaped_ = true;
  if (WIFEXITED(status)) result_.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) result_.signal = WTERMSIG(status);
}

bool Subprocess::Running() {
  if (reaped_) return false;
  int status = 0;
  const pid_t done = waitpid(pid_, &status, WNOHANG);
  if (done == pid_) SetExitStatus(status);
  return !reaped_;
}

ProcessResult Subprocess::Wait() {
  while (Pump()) {
  }
  if (!reaped_) {
    int status = 0;
    pid_t done;
    while ((done = waitpid(pid_, &status, 0)) < 0 && errno == EINTR) {
    }
    if (done == pid_) SetExitStatus(status);
  }
  return result_;
}

ProcessResult RunProcess(const std::vector<std::string>& argv,
                         const std::vector<std::string>& env) {
  std::unique_ptr<Subprocess> process = Subprocess::Start(argv, env);
  if (process == nullptr) return ProcessResult{};
  return process->Wait();
}

}  // namespace luxrl::testing
