#include "common/util/progress.h"

#include <sys/ioctl.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/clock.h"

namespace luxrl::util {
namespace {

constexpr int kBarCells = 24;
constexpr char kEraseToEnd[] = "\x1b[K";

ProgressMode Resolve(ProgressMode mode, FILE* out) {
  if (out == nullptr) return ProgressMode::kOff;
  if (mode != ProgressMode::kAuto) return mode;
  const char* term = std::getenv("TERM");
  const bool dumb = term != nullptr && std::string(term) == "dumb";
  return isatty(fileno(out)) != 0 && !dumb ? ProgressMode::kBar
                                           : ProgressMode::kLines;
}

ProgressOptions WithClock(ProgressOptions options) {
  if (!options.clock) options.clock = MonotonicSeconds;
  return options;
}

int Columns(const ProgressOptions& options) {
  if (options.width > 0) return options.width;
  if (options.out != nullptr) {
    winsize size{};
    if (ioctl(fileno(options.out), TIOCGWINSZ, &size) == 0 && size.ws_col > 0) {
      return size.ws_col;
    }
  }
  if (const char* columns = std::getenv("COLUMNS")) {
    const int n = std::atoi(columns);
    if (n > 0) return n;
  }
  return 80;
}

// "0:07", "12:03", "1:02:03": short enough to redraw without jitter.
std::string ClockText(double seconds) {
  const int64_t s = static_cast<int64_t>(std::llround(std::max(0.0, seconds)));
  if (s < 3600) return absl::StrFormat("%d:%02d", s / 60, s % 60);
  return absl::StrFormat("%d:%02d:%02d", s / 3600, s / 60 % 60, s % 60);
}

// "7.3 s", "42 s", "3 min 05 s", "2 h 07 min": for logs.
std::string DurationText(double seconds) {
  seconds = std::max(0.0, seconds);
  if (seconds < 10) return absl::StrFormat("%.1f s", seconds);
  const int64_t s = static_cast<int64_t>(std::llround(seconds));
  if (s < 60) return absl::StrFormat("%d s", s);
  if (s < 3600) return absl::StrFormat("%d min %02d s", s / 60, s % 60);
  return absl::StrFormat("%d h %02d min", s / 3600, s / 60 % 60);
}

std::string RateText(double rate, const std::string& unit) {
  if (rate < 1) return absl::StrFormat("%.2f %s/s", rate, unit);
  if (rate < 100) return absl::StrFormat("%.1f %s/s", rate, unit);
  return absl::StrFormat("%.0f %s/s", rate, unit);
}

}  // namespace

bool ParseProgressMode(const std::string& text, ProgressMode* mode) {
  static constexpr std::pair<const char*, ProgressMode> kNames[] = {
      {"auto", ProgressMode::kAuto},
      {"bar", ProgressMode::kBar},
      {"lines", ProgressMode::kLines},
      {"off", ProgressMode::kOff}};
  for (const auto& [name, value] : kNames) {
    if (text == name) {
      *mode = value;
      return true;
    }
  }
  return false;
}

bool ConsumeProgressFlag(int argc, char** argv, int& i, ProgressMode* mode,
                         std::string* error) {
  const std::string arg = argv[i];
  if (arg == "--no_progress") {
    *mode = ProgressMode::kOff;
    return true;
  }
  std::string value;
  if (arg == "--progress") {
    if (i + 1 >= argc) {
      *error = "--progress needs a mode (auto, bar, lines or off)";
      return true;
    }
    value = argv[++i];
  } else if (arg.rfind("--progress=", 0) == 0) {
    value = arg.substr(11);
  } else {
    return false;
  }
  if (!ParseProgressMode(value, mode)) {
    *error = absl::StrCat("--progress is auto, bar, lines or off, not \"",
                          value, "\"");
  }
  return true;
}

Progress::Progress(ProgressOptions options)
    : options_(WithClock(std::move(options))),
      mode_(Resolve(options_.mode, options_.out)),
      start_(options_.clock()) {
  if (mode_ == ProgressMode::kBar) {
    width_ = Columns(options_);
    // At once, so that a person sees the tool has started.
    std::lock_guard<std::mutex> lock(mutex_);
    Draw(start_);
  } else {
    next_draw_.store(start_ + options_.line_seconds);
  }
}

Progress::Progress(std::string label, int64_t total, std::string unit,
                   ProgressMode mode)
    : Progress([&] {
        ProgressOptions options;
        options.label = std::move(label);
        options.total = total;
        options.unit = std::move(unit);
        options.mode = mode;
        return options;
      }()) {}

Progress::~Progress() { Finish(); }

double Progress::Now() const { return options_.clock(); }

void Progress::Add(int64_t n) {
  done_.fetch_add(n, std::memory_order_relaxed);
  if (mode_ == ProgressMode::kOff) return;
  MaybeDraw(Now());
}

void Progress::SetItem(const std::string& item) {
  if (mode_ == ProgressMode::kOff) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    item_ = item;
  }
  MaybeDraw(Now());
}

void Progress::MaybeDraw(double now) {
  // The unlocked check keeps Add to an atomic load between redraws.
  if (now < next_draw_.load(std::memory_order_relaxed)) return;
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_ || now < next_draw_.load(std::memory_order_relaxed)) return;
  Draw(now);
}

std::string Progress::Numbers(double now, bool bar) const {
  const int64_t done = done_.load(std::memory_order_relaxed);
  const int64_t total = options_.total;
  const double elapsed = now - start_;
  const double rate = elapsed > 0 && done > 0 ? done / elapsed : 0;
  const char* gap = bar ? "  " : " ";
  std::string text;
  if (total > 0) {
    absl::StrAppend(&text, done, "/", total);
    if (!bar) {
      const int64_t percent = std::min<int64_t>(100, done * 100 / total);
      absl::StrAppend(&text, " (", percent, "%)");
    }
  } else {
    absl::StrAppend(&text, done, " ", options_.unit);
  }
  if (rate > 0) absl::StrAppend(&text, gap, RateText(rate, options_.unit));
  if (total > 0 && rate > 0) {
    const double eta = std::max<int64_t>(0, total - done) / rate;
    absl::StrAppend(&text, gap, "ETA ",
                    bar ? ClockText(eta) : DurationText(eta));
  } else if (total <= 0) {
    absl::StrAppend(&text, gap,
                    bar ? ClockText(elapsed)
                        : absl::StrCat("elapsed ", DurationText(elapsed)));
  }
  return text;
}

void Progress::Draw(double now) {
  if (mode_ == ProgressMode::kLines) {
    // All done: the summary of Finish says it.
    if (options_.total > 0 &&
        done_.load(std::memory_order_relaxed) >= options_.total) {
      return;
    }
    std::string line = absl::StrCat(options_.label, ": ", Numbers(now, false));
    if (!item_.empty()) absl::StrAppend(&line, "  ", item_);
    std::fprintf(options_.out, "%s\n", line.c_str());
    std::fflush(options_.out);
    next_draw_.store(now + options_.line_seconds, std::memory_order_relaxed);
    return;
  }
  std::string line = options_.label;
  if (options_.total > 0) {
    const int64_t done =
        std::min(done_.load(std::memory_order_relaxed), options_.total);
    const int filled = static_cast<int>(done * kBarCells / options_.total);
    absl::StrAppend(&line, " [", std::string(filled, '#'),
                    std::string(kBarCells - filled, '.'), "]");
  }
  absl::StrAppend(&line, "  ", Numbers(now, true));
  // The line must fit the terminal, or the '\r' redraws go down the screen;
  // an item's end (a file's name) says more than its start.
  // An item cut to fewer than 8 columns would say nothing.
  const size_t fit = static_cast<size_t>(std::max(width_ - 1, 10));
  if (!item_.empty() && line.size() + 2 + 8 <= fit) {
    const size_t room = fit - line.size() - 2;
    absl::StrAppend(&line, "  ",
                    item_.size() <= room
                        ? item_
                        : "..." + item_.substr(item_.size() - (room - 3)));
  }
  if (line.size() > fit) line.resize(fit);
  std::fprintf(options_.out, "\r%s%s", line.c_str(), kEraseToEnd);
  std::fflush(options_.out);
  shown_ = true;
  next_draw_.store(now + options_.redraw_seconds, std::memory_order_relaxed);
}

void Progress::Clear() {
  if (mode_ != ProgressMode::kBar) return;
  std::lock_guard<std::mutex> lock(mutex_);
  if (!shown_ || finished_) return;
  std::fprintf(options_.out, "\r%s", kEraseToEnd);
  std::fflush(options_.out);
  shown_ = false;
  // Back at the next call, not a redraw interval later.
  next_draw_.store(-std::numeric_limits<double>::infinity(),
                   std::memory_order_relaxed);
}

void Progress::Finish() {
  if (mode_ == ProgressMode::kOff) return;
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  const double elapsed = Now() - start_;
  const int64_t done = done_.load(std::memory_order_relaxed);
  std::string line = absl::StrCat(options_.label, ": ", done);
  if (options_.total > 0) absl::StrAppend(&line, "/", options_.total);
  absl::StrAppend(&line, " ", options_.unit, " in ", DurationText(elapsed));
  if (elapsed > 0 && done > 0) {
    absl::StrAppend(&line, " (", RateText(done / elapsed, options_.unit), ")");
  }
  if (mode_ == ProgressMode::kBar) {
    std::fprintf(options_.out, "\r%s%s\n", line.c_str(), kEraseToEnd);
  } else {
    std::fprintf(options_.out, "%s\n", line.c_str());
  }
  std::fflush(options_.out);
}

void Progress::Stop() {
  if (mode_ == ProgressMode::kOff) return;
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  if (shown_) {
    std::fprintf(options_.out, "\r%s", kEraseToEnd);
    std::fflush(options_.out);
  }
}

}  // namespace luxrl::util
