// lux_trace_check FILE...: replays conformance traces through the C++ engine
// and compares every step with the official engine's recording. Prints one line
// per file, "OK <steps> <file>" or "MISMATCH <file>: <first difference>" (or
// "ERROR <file>: <reason>"), and exits 1 if any file does not match, 2 on usage
// errors.
#include <cstdio>
#include <string>

#include "common/lux/conformance.h"
#include "common/lux/trace.h"

int main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "--help" ||
      std::string(argv[1]) == "-h") {
    std::fprintf(stderr,
                 "usage: %s TRACE.jsonl.gz...\n"
                 "Replays each lux-s2-trace/1 file and compares every step "
                 "with the recording.\n",
                 argv[0]);
    return 2;
  }
  int bad = 0;
  int steps = 0;
  for (int i = 1; i < argc; ++i) {
    absl::StatusOr<luxrl::lux::Trace> trace = luxrl::lux::ReadTrace(argv[i]);
    if (!trace.ok()) {
      // The reason without the file name that the message starts with.
      std::string reason(trace.status().message());
      const std::string path = argv[i];
      if (reason.compare(0, path.size(), path) == 0) {
        reason.erase(0, path.size());
        if (reason.compare(0, 2, ": ") == 0) reason.erase(0, 2);
        if (reason.compare(0, 1, " ") == 0) reason.erase(0, 1);
      }
      std::printf("ERROR %s: %s\n", argv[i], reason.c_str());
      ++bad;
      continue;
    }
    const luxrl::lux::TraceCheckResult r = luxrl::lux::CheckTrace(*trace);
    if (r.ok) {
      std::printf("OK %d %s\n", r.steps_checked, argv[i]);
      steps += r.steps_checked;
    } else {
      std::printf("MISMATCH %s: %s\n", argv[i], r.mismatch.c_str());
      ++bad;
    }
    std::fflush(stdout);
  }
  std::fprintf(stderr, "%d of %d files OK, %d steps checked\n", argc - 1 - bad,
               argc - 1, steps);
  return bad == 0 ? 0 : 1;
}
