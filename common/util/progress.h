// Progress of a long tool on stderr: a bar redrawn in place on a terminal,
// a plain line every few seconds otherwise (logs, CI), or nothing.
//
//   util::Progress progress("lux_trace_check", n, "files", mode);
//   for (...) { progress.SetItem(path); ...; progress.Clear();
//               std::printf(result); progress.Add(1); }
//   progress.Finish();  // "lux_trace_check: 53/53 files in 12 s (4.3 files/s)"
//
// Bar (terminal):  `LABEL [#####.....]  23/53  4.1 files/s  ETA 0:07  ITEM`,
// redrawn with '\r' and "\x1b[K" at most every redraw_seconds; Finish()
// replaces it with the summary and a newline. Lines (not a terminal):
// `LABEL: 23/53 (43%) 4.1 files/s ETA 7 s  ITEM` at most every line_seconds,
// then the summary. Off: nothing. An unknown total (0) shows the count and
// the elapsed time instead of a fraction and an ETA.
//
// Output goes only to options.out (stderr by default), never to stdout, so a
// tool's results on stdout are unchanged. A tool that prints results to a
// terminal while the bar is shown calls Clear() first.
//
// Thread-safety: Add, SetItem, Clear, Finish and Stop may be called from
// several threads at once. Add is cheap (an atomic add and a clock read; it
// locks and writes only when a redraw is due), so it may be called per
// iteration of a benchmark loop, outside the timed part.
#ifndef LUXRL_COMMON_UTIL_PROGRESS_H_
#define LUXRL_COMMON_UTIL_PROGRESS_H_

#include <atomic>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <mutex>
#include <string>

namespace luxrl::util {

enum class ProgressMode {
  kAuto,   // kBar when out is a terminal and TERM is not "dumb", else kLines
  kBar,    // one line redrawn in place
  kLines,  // plain lines
  kOff,    // nothing
};

// "auto", "bar", "lines" or "off"; false for anything else.
bool ParseProgressMode(const std::string& text, ProgressMode* mode);

// The --progress flag of a tool at argv[i]: "--progress MODE" (i advances),
// "--progress=MODE", or "--no_progress" (kOff). Returns false when argv[i] is
// none of these; a missing or unknown MODE sets *error.
bool ConsumeProgressFlag(int argc, char** argv, int& i, ProgressMode* mode,
                         std::string* error);

// The flag's lines for a tool's usage text, to print after two spaces (no
// trailing newline).
inline constexpr char kProgressFlagHelp[] =
    "--progress MODE  progress on stderr; MODE is auto (the default: a bar on\n"
    "                   a terminal, else a line every 10 s), bar, lines or\n"
    "                   off; --no_progress is --progress off";

struct ProgressOptions {
  std::string label;           // the tool's name, starts every line
  int64_t total = 0;           // 0: unknown
  std::string unit = "items";  // plural: "files", "games", "maps", "steps"
  ProgressMode mode = ProgressMode::kAuto;
  FILE* out = stderr;             // not owned; must outlive the Progress
  std::function<double()> clock;  // seconds; empty: MonotonicSeconds
  double redraw_seconds = 0.1;    // kBar: least time between redraws
  double line_seconds = 10;       // kLines: least time between lines
  int width = 0;  // kBar: columns; 0: the terminal's, else $COLUMNS, else 80
};

class Progress {
 public:
  explicit Progress(ProgressOptions options);
  // The usual case: on stderr, the monotonic clock, the default intervals.
  Progress(std::string label, int64_t total, std::string unit,
           ProgressMode mode);
  ~Progress();  // Finish()es if neither Finish nor Stop was called.

  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // n more units done; redraws (or prints a line) when one is due.
  void Add(int64_t n = 1);

  // Names what is worked on now (shown after the numbers; a long name loses
  // its front). Redraws when due.
  void SetItem(const std::string& item);

  // kBar: erases the bar so the caller can write a line to the terminal;
  // the next Add or SetItem draws it again. Other modes: nothing.
  void Clear();

  // Prints the summary (count, elapsed time, rate) on its own line; later
  // calls do nothing.
  void Finish();

  // Ends without a summary (e.g. before an error message): erases the bar.
  void Stop();

  // The resolved mode: kBar, kLines or kOff (never kAuto).
  ProgressMode mode() const { return mode_; }
  int64_t done() const { return done_.load(std::memory_order_relaxed); }

 private:
  double Now() const;
  // Draws when now is past the next redraw time; takes mutex_.
  void MaybeDraw(double now);
  // Needs mutex_.
  void Draw(double now);
  std::string Numbers(double now, bool bar) const;

  const ProgressOptions options_;
  const ProgressMode mode_;
  const double start_;
  int width_ = 80;
  std::atomic<int64_t> done_{0};
  std::atomic<double> next_draw_{0};
  std::mutex mutex_;
  std::string item_;       // guarded by mutex_
  bool shown_ = false;     // kBar: the bar is on the line; guarded by mutex_
  bool finished_ = false;  // guarded by mutex_
};

}  // namespace luxrl::util

#endif  // LUXRL_COMMON_UTIL_PROGRESS_H_
