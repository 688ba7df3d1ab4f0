// lux_trace_check FILE...: replays conformance traces through the C++ engine
// and compares every step with the official engine's recording. Prints one line
// per file, "OK <steps> <file>" or "MISMATCH <file>: <first difference>" (or
// "ERROR <file>: <reason>"), and exits 1 if any file does not match, 2 on usage
// errors. Progress goes to stderr (--progress, common/util/progress.h).
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "common/lux/conformance.h"
#include "common/lux/trace.h"
#include "common/util/progress.h"

int main(int argc, char** argv) {
  std::vector<std::string> paths;
  luxrl::util::ProgressMode mode = luxrl::util::ProgressMode::kAuto;
  std::string error;
  bool help = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      help = true;
    } else if (!luxrl::util::ConsumeProgressFlag(argc, argv, i, &mode,
                                                 &error)) {
      paths.push_back(arg);
    }
  }
  if (help || paths.empty() || !error.empty()) {
    if (!error.empty()) std::fprintf(stderr, "%s\n", error.c_str());
    std::fprintf(stderr,
                 "usage: %s [--progress MODE] TRACE.jsonl.gz...\n"
                 "Replays each lux-s2-trace/1 file and compares every step "
                 "with the recording.\n  %s\n",
                 argv[0], luxrl::util::kProgressFlagHelp);
    return 2;
  }
  luxrl::util::Progress progress(
      "lux_trace_check", static_cast<int64_t>(paths.size()), "files", mode);
  int bad = 0;
  int steps = 0;
  for (const std::string& path : paths) {
    progress.SetItem(std::filesystem::path(path).filename().string());
    std::string result;
    absl::StatusOr<luxrl::lux::Trace> trace = luxrl::lux::ReadTrace(path);
    if (!trace.ok()) {
      // The reason without the file name that the message starts with.
      std::string reason(trace.status().message());
      if (reason.compare(0, path.size(), path) == 0) {
        reason.erase(0, path.size());
        if (reason.compare(0, 2, ": ") == 0) reason.erase(0, 2);
        if (reason.compare(0, 1, " ") == 0) reason.erase(0, 1);
      }
      result = "ERROR " + path + ": " + reason;
      ++bad;
    } else if (const luxrl::lux::TraceCheckResult r =
                   luxrl::lux::CheckTrace(*trace);
               r.ok) {
      result = "OK " + std::to_string(r.steps_checked) + " " + path;
      steps += r.steps_checked;
    } else {
      result = "MISMATCH " + path + ": " + r.mismatch;
      ++bad;
    }
    // Counted first: the bar comes back (next file, updated count) with the
    // next SetItem. Cleared so that the result has a line of its own when
    // stdout is the same terminal.
    progress.Add(1);
    progress.Clear();
    std::printf("%s\n", result.c_str());
    std::fflush(stdout);
  }
  progress.Finish();
  const int files = static_cast<int>(paths.size());
  std::fprintf(stderr, "%d of %d files OK, %d steps checked\n", files - bad,
               files, steps);
  return bad == 0 ? 0 : 1;
}
