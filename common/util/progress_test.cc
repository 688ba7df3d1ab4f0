#include "common/util/progress.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_split.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::util {
namespace {

using ::testing::ElementsAre;
using ::testing::EndsWith;
using ::testing::HasSubstr;
using ::testing::IsEmpty;
using ::testing::StartsWith;

// What a Progress writes, read back from a temporary file.
class Captured {
 public:
  Captured() : file_(std::tmpfile()) {}
  ~Captured() { std::fclose(file_); }
  FILE* file() const { return file_; }
  std::string Text() const {
    std::fflush(file_);
    const long end = std::ftell(file_);
    std::string text(static_cast<size_t>(end), '\0');
    std::rewind(file_);
    const size_t read = std::fread(text.data(), 1, text.size(), file_);
    text.resize(read);
    std::fseek(file_, 0, SEEK_END);
    return text;
  }
  std::vector<std::string> Lines() const {
    return absl::StrSplit(Text(), '\n', absl::SkipEmpty());
  }

 private:
  FILE* file_;
};

ProgressOptions Options(ProgressMode mode, FILE* out, const double* now) {
  ProgressOptions o;
  o.label = "tool";
  o.unit = "files";
  o.mode = mode;
  o.out = out;
  o.clock = [now] { return *now; };
  o.width = 80;
  return o;
}

int Count(const std::string& text, char c) {
  return static_cast<int>(std::count(text.begin(), text.end(), c));
}

TEST(ProgressTest, LinesAtMostEveryIntervalWithRateAndEta) {
  Captured out;
  double now = 100;
  ProgressOptions o = Options(ProgressMode::kLines, out.file(), &now);
  o.total = 50;
  Progress progress(o);
  EXPECT_EQ(progress.mode(), ProgressMode::kLines);
  now = 101;
  progress.Add(5);
  progress.SetItem("c.jsonl.gz");
  EXPECT_THAT(out.Text(), IsEmpty());  // no line before 10 s
  now = 110;
  progress.Add(15);
  now = 115;
  progress.Add(10);  // within 10 s of the last line
  now = 120;
  progress.Add(10);
  now = 135;
  progress.Add(10);  // all done: no line, the summary follows
  progress.Finish();
  progress.Add(1);  // after Finish: counted, not shown
  now = 200;
  progress.Finish();
  EXPECT_THAT(out.Lines(),
              ElementsAre("tool: 20/50 (40%) 2.0 files/s ETA 15 s  c.jsonl.gz",
                          "tool: 40/50 (80%) 2.0 files/s ETA 5.0 s  c.jsonl.gz",
                          "tool: 50/50 files in 35 s (1.4 files/s)"));
  EXPECT_EQ(progress.done(), 51);
}

TEST(ProgressTest, LinesOfAnUnknownTotalShowTheElapsedTime) {
  Captured out;
  double now = 0;
  ProgressOptions o = Options(ProgressMode::kLines, out.file(), &now);
  o.unit = "maps";
  Progress progress(o);
  now = 200;
  progress.Add(30);
  now = 205;
  progress.Finish();
  EXPECT_THAT(out.Lines(),
              ElementsAre("tool: 30 maps 0.15 maps/s elapsed 3 min 20 s",
                          "tool: 30 maps in 3 min 25 s (0.15 maps/s)"));
}

TEST(ProgressTest, BarRedrawsInPlaceAndEndsWithTheSummaryOnANewline) {
  Captured out;
  double now = 0;
  ProgressOptions o = Options(ProgressMode::kBar, out.file(), &now);
  o.total = 4;
  Progress progress(o);
  EXPECT_EQ(out.Text(), "\rtool [........................]  0/4\x1b[K");
  now = 1;
  progress.Add(1);
  EXPECT_THAT(out.Text(),
              EndsWith("\rtool [######..................]  1/4  1.0 files/s  "
                       "ETA 0:03\x1b[K"));
  EXPECT_EQ(Count(out.Text(), '\n'), 0);
  now = 2;
  progress.Add(3);
  progress.Finish();
  const std::string text = out.Text();
  EXPECT_EQ(Count(text, '\r'), 4);
  EXPECT_EQ(Count(text, '\n'), 1);
  EXPECT_THAT(text,
              EndsWith("\rtool [########################]  4/4  2.0 "
                       "files/s  ETA 0:00\x1b[K"
                       "\rtool: 4/4 files in 2.0 s (2.0 files/s)\x1b[K\n"));
}

TEST(ProgressTest, BarOfAnUnknownTotalShowsCountAndElapsedTime) {
  Captured out;
  double now = 0;
  ProgressOptions o = Options(ProgressMode::kBar, out.file(), &now);
  o.unit = "games";
  Progress progress(o);
  now = 75;
  progress.Add(150);
  EXPECT_THAT(out.Text(),
              EndsWith("\rtool  150 games  2.0 games/s  1:15\x1b[K"));
}

TEST(ProgressTest, BarRedrawsAtMostTenTimesASecond) {
  Captured out;
  double now = 0;
  ProgressOptions o = Options(ProgressMode::kBar, out.file(), &now);
  o.total = 1000;
  Progress progress(o);
  for (int i = 1; i <= 1000; ++i) {
    now = i * 0.001;
    progress.Add(1);
  }
  // The first drawing and one per 0.1 s.
  const int draws = Count(out.Text(), '\r');
  EXPECT_GE(draws, 10);
  EXPECT_LE(draws, 11);
}

TEST(ProgressTest, ClearErasesTheBarAndTheNextCallRedrawsIt) {
  Captured out;
  double now = 0;
  ProgressOptions o = Options(ProgressMode::kBar, out.file(), &now);
  o.total = 10;
  Progress progress(o);
  progress.Clear();
  EXPECT_THAT(out.Text(), EndsWith("]  0/10\x1b[K\r\x1b[K"));
  progress.Clear();  // nothing shown: nothing to erase
  EXPECT_EQ(Count(out.Text(), '\r'), 2);
  now = 0.0625;  // within the redraw interval
  progress.Add(1);
  EXPECT_THAT(out.Text(), EndsWith("1/10  16.0 files/s  ETA 0:01\x1b[K"));
}

TEST(ProgressTest, LongItemsLoseTheirFrontToFitTheWidth) {
  Captured out;
  double now = 0;
  ProgressOptions o = Options(ProgressMode::kBar, out.file(), &now);
  o.width = 50;
  o.total = 2;
  Progress progress(o);
  now = 1;
  progress.SetItem("/very/long/path/to/some/trace-file-name.jsonl.gz");
  const std::string text = out.Text();
  const std::string last = text.substr(text.rfind('\r') + 1);
  // 49 columns and the erase sequence.
  EXPECT_EQ(last, "tool [........................]  0/2  ...jsonl.gz\x1b[K");
}

TEST(ProgressTest, StopEndsWithoutASummary) {
  Captured out;
  double now = 0;
  ProgressOptions o = Options(ProgressMode::kBar, out.file(), &now);
  {
    Progress progress(o);
    progress.Add(2);
    progress.Stop();
  }
  EXPECT_THAT(out.Text(), EndsWith("\r\x1b[K"));
  EXPECT_EQ(Count(out.Text(), '\n'), 0);
}

TEST(ProgressTest, TheDestructorFinishes) {
  Captured out;
  double now = 0;
  { Progress progress(Options(ProgressMode::kLines, out.file(), &now)); }
  EXPECT_THAT(out.Lines(), ElementsAre("tool: 0 files in 0.0 s"));
}

TEST(ProgressTest, OffPrintsNothing) {
  Captured out;
  double now = 0;
  ProgressOptions o = Options(ProgressMode::kOff, out.file(), &now);
  o.total = 3;
  Progress progress(o);
  progress.SetItem("x");
  for (int i = 0; i < 3; ++i) {
    now += 20;
    progress.Add(1);
  }
  progress.Clear();
  progress.Finish();
  EXPECT_THAT(out.Text(), IsEmpty());
  EXPECT_EQ(progress.done(), 3);
}

TEST(ProgressTest, AutoIsLinesWhenTheStreamIsNoTerminal) {
  Captured out;
  double now = 0;
  Progress progress(Options(ProgressMode::kAuto, out.file(), &now));
  EXPECT_EQ(progress.mode(), ProgressMode::kLines);
  progress.Stop();
}

TEST(ProgressTest, AddFromSeveralThreadsSums) {
  Captured out;
  std::atomic<int64_t> ticks{0};
  ProgressOptions o;
  o.label = "tool";
  o.unit = "steps";
  o.mode = ProgressMode::kBar;
  o.out = out.file();
  o.total = 40000;
  o.width = 80;
  // Every call a tick later: the threads redraw as they go.
  o.clock = [&ticks] { return 1e-4 * static_cast<double>(ticks++); };
  Progress progress(o);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&progress] {
      for (int i = 0; i < 10000; ++i) progress.Add(1);
    });
  }
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(progress.done(), 40000);
  progress.Finish();
  const std::string text = out.Text();
  EXPECT_GT(Count(text, '\r'), 10);
  EXPECT_THAT(text.substr(text.rfind('\r')),
              StartsWith("\rtool: 40000/40000 steps in"));
}

TEST(ProgressTest, ConsumesTheProgressFlags) {
  std::string a0 = "tool", a1 = "--progress", a2 = "bar", a3 = "--no_progress",
              a4 = "--progress=lines", a5 = "--progress=fancy", a6 = "x";
  char* argv[] = {a0.data(), a1.data(), a2.data(), a3.data(),
                  a4.data(), a5.data(), a6.data()};
  const int argc = 7;
  ProgressMode mode = ProgressMode::kAuto;
  std::string error;
  int i = 1;
  EXPECT_TRUE(ConsumeProgressFlag(argc, argv, i, &mode, &error));
  EXPECT_EQ(i, 2);
  EXPECT_EQ(mode, ProgressMode::kBar);
  i = 3;
  EXPECT_TRUE(ConsumeProgressFlag(argc, argv, i, &mode, &error));
  EXPECT_EQ(mode, ProgressMode::kOff);
  i = 4;
  EXPECT_TRUE(ConsumeProgressFlag(argc, argv, i, &mode, &error));
  EXPECT_EQ(mode, ProgressMode::kLines);
  EXPECT_THAT(error, IsEmpty());
  i = 5;
  EXPECT_TRUE(ConsumeProgressFlag(argc, argv, i, &mode, &error));
  EXPECT_THAT(error, HasSubstr("not \"fancy\""));
  error.clear();
  i = 6;
  EXPECT_FALSE(ConsumeProgressFlag(argc, argv, i, &mode, &error));
  char* missing[] = {a0.data(), a1.data()};
  i = 1;
  EXPECT_TRUE(ConsumeProgressFlag(2, missing, i, &mode, &error));
  EXPECT_THAT(error, HasSubstr("needs a mode"));
}

}  // namespace
}  // namespace luxrl::util
