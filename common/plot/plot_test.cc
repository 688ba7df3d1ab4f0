#include <sys/wait.h>
#include <zlib.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/plot/canvas.h"
#include "common/plot/curves.h"
#include "common/plot/font.h"
#include "common/util/file_system.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::plot {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

// ---------------------------------------------------------------------------
// An independent PNG reader for what the writer makes: 8-bit RGB, every
// chunk's CRC checked, IDAT inflated, one filter byte (0 = none, or any of
// the 5 standard filters) per row.
// ---------------------------------------------------------------------------

struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
  Rgb At(int x, int y) const {
    const size_t i = (static_cast<size_t>(y) * width + x) * 3;
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
};

uint32_t U32(const std::string& s, size_t at) {
  return (uint32_t{static_cast<uint8_t>(s[at])} << 24) |
         (uint32_t{static_cast<uint8_t>(s[at + 1])} << 16) |
         (uint32_t{static_cast<uint8_t>(s[at + 2])} << 8) |
         uint32_t{static_cast<uint8_t>(s[at + 3])};
}

int Paeth(int a, int b, int c) {
  const int p = a + b - c;
  const int pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  if (pa <= pb && pa <= pc) return a;
  return pb <= pc ? b : c;
}

// Fails the test (and returns an empty image) on anything malformed.
Image DecodePng(const std::string& png) {
  Image image;
  EXPECT_GE(png.size(), 8u);
  if (png.size() < 8 || png.compare(0, 8, "\x89PNG\r\n\x1a\n") != 0) {
    ADD_FAILURE() << "no PNG signature";
    return {};
  }
  std::string idat;
  bool seen_end = false;
  size_t at = 8;
  while (at + 12 <= png.size() && !seen_end) {
    const uint32_t length = U32(png, at);
    if (at + 12 + length > png.size()) break;
    const std::string type = png.substr(at + 4, 4);
    const std::string body = png.substr(at + 4, 4 + length);
    const uint32_t crc = U32(png, at + 8 + length);
    EXPECT_EQ(crc, crc32(0, reinterpret_cast<const Bytef*>(body.data()),
                         static_cast<uInt>(body.size())))
        << "CRC of " << type;
    const std::string data = body.substr(4);
    if (type == "IHDR") {
      EXPECT_EQ(length, 13u);
      image.width = static_cast<int>(U32(data, 0));
      image.height = static_cast<int>(U32(data, 4));
      EXPECT_EQ(static_cast<uint8_t>(data[8]), 8) << "bit depth";
      EXPECT_EQ(static_cast<uint8_t>(data[9]), 2) << "colour type (RGB)";
      EXPECT_EQ(data.substr(10), std::string(3, '\0'))
          << "compression, filter, interlace";
    } else if (type == "IDAT") {
      idat += data;
    } else if (type == "IEND") {
      seen_end = true;
    }
    at += 12 + length;
  }
  EXPECT_TRUE(seen_end) << "no IEND";
  EXPECT_EQ(at, png.size()) << "bytes after IEND, or a truncated chunk";
  if (image.width <= 0 || image.height <= 0) {
    ADD_FAILURE() << "no IHDR";
    return {};
  }
  const size_t stride = static_cast<size_t>(image.width) * 3;
  uLongf raw_size = static_cast<uLongf>((stride + 1) * image.height);
  std::vector<uint8_t> raw(raw_size);
  const int inflated =
      uncompress(raw.data(), &raw_size,
                 reinterpret_cast<const Bytef*>(idat.data()), idat.size());
  if (inflated != Z_OK || raw_size != raw.size()) {
    ADD_FAILURE() << "IDAT does not inflate to the image (" << inflated << ")";
    return {};
  }
  image.rgb.resize(stride * image.height);
  for (int y = 0; y < image.height; ++y) {
    const uint8_t filter = raw[y * (stride + 1)];
    const uint8_t* in = &raw[y * (stride + 1) + 1];
    uint8_t* out = &image.rgb[y * stride];
    const uint8_t* up = y > 0 ? out - stride : nullptr;
    if (filter > 4) {
      ADD_FAILURE() << "row " << y << " has filter " << int{filter};
      return {};
    }
    for (size_t i = 0; i < stride; ++i) {
      const int a = i >= 3 ? out[i - 3] : 0, b = up ? up[i] : 0;
      const int c = i >= 3 && up ? up[i - 3] : 0;
      const int predictor = filter == 0   ? 0
                            : filter == 1 ? a
                            : filter == 2 ? b
                            : filter == 3 ? (a + b) / 2
                                          : Paeth(a, b, c);
      out[i] = static_cast<uint8_t>(in[i] + predictor);
    }
  }
  return image;
}

std::string ReadFile(const std::string& path) {
  absl::StatusOr<std::string> text = util::PosixFileSystem()->ReadFile(path);
  EXPECT_OK(text.status());
  return text.ok() ? *text : "";
}

void WriteFile(const std::string& path, const std::string& text) {
  ASSERT_OK(util::PosixFileSystem()->WriteFileAtomic(path, text));
}

std::string TempDir(const std::string& name) {
  const std::string dir =
      absl::StrCat(::testing::TempDir(), "/plot_test_", name, "_", getpid());
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// A metrics.csv like the distributed learner's: `rows` updates, two eval
// anchors with results every 10th update (NaN otherwise).
std::string LearnerCsv(int rows) {
  std::string text =
      "update,env_steps,sps,lag_p50,lag_p95,lag_max,dropped_policy_lag,"
      "episodes,episode_return,episode_length,win_rate,ice_dug,water_made,"
      "learning_rate,policy_loss,value_loss,entropy,approx_kl,clip_fraction,"
      "eval_version,eval_idle_games,eval_idle_win_rate,eval_idle_low,"
      "eval_idle_high,eval_ice_miner_games,eval_ice_miner_win_rate,"
      "eval_ice_miner_low,eval_ice_miner_high\n";
  for (int u = 1; u <= rows; ++u) {
    const double t = static_cast<double>(u) / rows;
    const bool eval = u % 10 == 0;
    const std::string e1 = eval ? absl::StrCat(0.5 + 0.4 * t) : "nan";
    const std::string e2 = eval ? absl::StrCat(0.2 + 0.5 * t) : "nan";
    const std::string band1 =
        eval ? absl::StrCat(0.4 + 0.4 * t, ",", 0.6 + 0.35 * t) : "nan,nan";
    const std::string band2 =
        eval ? absl::StrCat(0.1 + 0.5 * t, ",", 0.3 + 0.5 * t) : "nan,nan";
    text += absl::StrCat(
        u, ",", u * 2560, ",", 20 + (u % 7), ",", u % 3, ",", u % 5, ",", u % 6,
        ",", u > rows / 2 ? 3 : 0, ",", u, ",",
        u % 4 == 0 ? std::string("nan") : absl::StrCat(std::sin(u * 0.1) + t),
        ",", 100 + u, ",", t, ",", 50 * t, ",", 12 * t, ",", 0.0003, ",",
        0.01 * std::cos(u), ",", u == 1 ? 500.0 : 1.0 / u + 0.1, ",", 4 - 2 * t,
        ",", 0.01 + 0.001 * (u % 5), ",", 0.1 + 0.01 * (u % 9), ",",
        eval ? absl::StrCat(u - 1) : "nan", ",", eval ? "24" : "nan", ",", e1,
        ",", band1, ",", eval ? "24" : "nan", ",", e2, ",", band2, "\n");
  }
  return text;
}

// train_local's column set (no lag_*, eval_*, dropped_*).
std::string TrainLocalCsv(int rows) {
  std::string text =
      "update,env_steps,sps,episodes,episode_return,episode_length,win_rate,"
      "ice_dug,water_made,learning_rate,policy_loss,value_loss,entropy,"
      "approx_kl,clip_fraction\n";
  for (int u = 1; u <= rows; ++u) {
    text += absl::StrCat(u, ",", u * 1024, ",", 300 + u, ",", u, ",", u * 0.5,
                         ",", 1000, ",", 0.5, ",", u * 2, ",", u / 2, ",",
                         0.001, ",", -0.01, ",", 2.0 / u, ",", 5 - 0.01 * u,
                         ",", 0.02, ",", 0.2, "\n");
  }
  return text;
}

int CountDistinctColours(const Image& image) {
  std::set<uint32_t> colours;
  for (size_t i = 0; i < image.rgb.size(); i += 3) {
    colours.insert((uint32_t{image.rgb[i]} << 16) |
                   (uint32_t{image.rgb[i + 1]} << 8) | image.rgb[i + 2]);
  }
  return static_cast<int>(colours.size());
}

int CountPixels(const Image& image, Rgb colour) {
  int count = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) count += image.At(x, y) == colour;
  }
  return count;
}

// ---------------------------------------------------------------------------
// Font and canvas.
// ---------------------------------------------------------------------------

TEST(FontTest, EveryPrintableCharacterHasAWellFormedGlyph) {
  for (int c = 32; c <= 126; ++c) {
    const std::string art = GlyphArt(static_cast<char>(c));
    ASSERT_EQ(art.size(), static_cast<size_t>(kGlyphWidth * kGlyphRows))
        << "'" << static_cast<char>(c) << "'";
    EXPECT_EQ(art.find_first_not_of(".#"), std::string::npos)
        << "'" << static_cast<char>(c) << "'";
    EXPECT_EQ(art.find('#') == std::string::npos, c == ' ')
        << "'" << static_cast<char>(c) << "' has no ink";
    EXPECT_LE(GlyphShift(static_cast<char>(c)) + kGlyphRows, kCellHeight);
  }
  // Distinct glyphs (a copy-paste slip would make two characters alike).
  std::set<std::string> seen;
  for (int c = 32; c <= 126; ++c) {
    seen.insert(absl::StrCat(GlyphShift(static_cast<char>(c)), GlyphArt(c)));
  }
  EXPECT_EQ(seen.size(), 95u);
  // Outside 32..126: '?'.
  EXPECT_STREQ(GlyphArt('\n'), GlyphArt('?'));
  EXPECT_STREQ(GlyphArt(static_cast<char>(200)), GlyphArt('?'));
  // Descenders reach below the baseline.
  EXPECT_TRUE(GlyphInk('g', 4, 7));
  EXPECT_FALSE(GlyphInk('a', 4, 7));
  EXPECT_FALSE(GlyphInk('A', -1, 0));
  EXPECT_FALSE(GlyphInk('A', kGlyphWidth, 0));
}

TEST(FontTest, TextWidthCountsCellsWithoutTrailingSpace) {
  EXPECT_EQ(TextWidth("", 1), 0);
  EXPECT_EQ(TextWidth("a", 1), 5);
  EXPECT_EQ(TextWidth("ab", 1), 11);
  EXPECT_EQ(TextWidth("ab", 3), 33);
  EXPECT_EQ(TextHeight(2), 18);
}

TEST(CanvasTest, TextPutsInkInsideItsBoxOnly) {
  Canvas canvas(100, 40, {255, 255, 255});
  const Rgb ink{10, 20, 30};
  canvas.DrawText(5, 5, "Hi 42", ink, 2);
  int inside = 0, outside = 0;
  for (int y = 0; y < 40; ++y) {
    for (int x = 0; x < 100; ++x) {
      if (canvas.At(x, y) != ink) continue;
      const bool in_box = x >= 5 && x < 5 + TextWidth("Hi 42", 2) && y >= 5 &&
                          y < 5 + TextHeight(2);
      (in_box ? inside : outside)++;
    }
  }
  EXPECT_GT(inside, 50);
  EXPECT_EQ(outside, 0);
  // 'H' at scale 2: its left stem is 2 pixels wide from the cell's top.
  EXPECT_EQ(canvas.At(5, 5), ink);
  EXPECT_EQ(canvas.At(6, 5), ink);
  EXPECT_EQ(canvas.At(7, 5), (Rgb{255, 255, 255}));
}

TEST(CanvasTest, LinesAreClippedAndFarPointsAreCheap) {
  Canvas canvas(50, 50, {0, 0, 0});
  const Rgb white{255, 255, 255};
  canvas.DrawLine(0, 0, 49, 49, white);
  for (int i = 0; i < 50; ++i) EXPECT_EQ(canvas.At(i, i), white) << i;
  canvas.SetClip({10, 10, 10, 10});
  // A line to a point a billion pixels away: drawn only inside the clip.
  canvas.DrawLine(0, 25, 1e9, 25, white, 3);
  canvas.DrawLine(15, -1e12, 15, 1e12, white);
  canvas.ResetClip();
  for (int x = 0; x < 50; ++x) {
    EXPECT_EQ(canvas.At(x, 25) == white, x == 25) << x;
  }
  EXPECT_EQ(canvas.At(15, 12), white);
  EXPECT_NE(canvas.At(15, 30), white);
  EXPECT_NE(canvas.At(15, 5), white);
  // Non-finite coordinates draw nothing.
  Canvas blank(20, 20, {0, 0, 0});
  blank.DrawLine(0, NAN, 10, 10, white);
  blank.DrawLine(0, 0, INFINITY, 10, white);
  EXPECT_EQ(CountPixels(DecodePng(blank.EncodePng()), white), 0);
  // A rectangle far larger than the canvas: only its visible part is
  // visited (4e18 pixels otherwise).
  blank.SetClip({5, 5, 5, 5});
  blank.FillRect({-2000000000, -2000000000, 2100000000, 2100000000}, white);
  blank.BlendRect({-1000000000, -1000000000, 2000000000, 2000000000}, white,
                  0.5);
  EXPECT_EQ(CountPixels(DecodePng(blank.EncodePng()), white), 25);
}

TEST(CanvasTest, BlendAndLighten) {
  Canvas canvas(2, 1, {0, 0, 0});
  canvas.Blend(0, 0, {200, 100, 0}, 0.5);
  EXPECT_EQ(canvas.At(0, 0), (Rgb{100, 50, 0}));
  EXPECT_EQ(Lighten({0, 100, 255}, 0.5), (Rgb{128, 178, 255}));
  const Image image = DecodePng(canvas.EncodePng());
  EXPECT_EQ(image.width, 2);
  EXPECT_EQ(image.At(0, 0), (Rgb{100, 50, 0}));
}

// ---------------------------------------------------------------------------
// Ticks.
// ---------------------------------------------------------------------------

TEST(TicksTest, StepsAreOneTwoOrFiveTimesAPowerOfTen) {
  EXPECT_THAT(NiceTicks(0, 1, 5).values, ElementsAre(0, 0.2, 0.4, 0.6, 0.8, 1));
  EXPECT_DOUBLE_EQ(NiceTicks(0, 1, 5).step, 0.2);
  EXPECT_DOUBLE_EQ(NiceTicks(0, 100, 4).step, 50);
  EXPECT_DOUBLE_EQ(NiceTicks(3, 97, 10).step, 10);
  EXPECT_THAT(NiceTicks(3, 97, 5).values, ElementsAre(20, 40, 60, 80));
  EXPECT_DOUBLE_EQ(NiceTicks(0, 7e6, 4).step, 2e6);
  EXPECT_DOUBLE_EQ(NiceTicks(0.0015, 0.0018, 3).step, 0.0001);
  EXPECT_THAT(NiceTicks(-1, 1, 2).values, ElementsAre(-1, 0, 1));
  for (double span : {1e-7, 0.3, 7.0, 123.0, 4.5e9}) {
    for (int target : {2, 5, 8}) {
      const Ticks ticks = NiceTicks(-span / 3, span, target);
      const double mantissa =
          ticks.step / std::pow(10, std::floor(std::log10(ticks.step)));
      EXPECT_TRUE(std::fabs(mantissa - 1) < 1e-9 ||
                  std::fabs(mantissa - 2) < 1e-9 ||
                  std::fabs(mantissa - 5) < 1e-9)
          << ticks.step;
      EXPECT_GE(ticks.values.size(), 1u);
      EXPECT_LE(ticks.values.size(), static_cast<size_t>(2.5 * target) + 1);
    }
  }
  // Degenerate ranges return one value instead of dividing by zero.
  EXPECT_THAT(NiceTicks(2, 2, 5).values, ElementsAre(2));
}

TEST(TicksTest, LabelsAreCompact) {
  EXPECT_EQ(FormatTick(0, 0.5), "0");
  EXPECT_EQ(FormatTick(1e-17, 0.2), "0");
  EXPECT_EQ(FormatTick(0.5, 0.5), "0.5");
  EXPECT_EQ(FormatTick(0.25, 0.05), "0.25");
  EXPECT_EQ(FormatTick(-2, 1), "-2");
  EXPECT_EQ(FormatTick(12000, 2000), "12k");
  EXPECT_EQ(FormatTick(1500, 500), "1.5k");
  EXPECT_EQ(FormatTick(3.4e6, 2e5), "3.4M");
  EXPECT_EQ(FormatTick(3e6, 1e6), "3M");
  EXPECT_EQ(FormatTick(2.5e9, 5e8), "2.5B");
  EXPECT_EQ(FormatTick(0.0016, 0.0001), "0.0016");
  EXPECT_EQ(FormatTick(1.5e-5, 5e-6), "1.5e-5");
  EXPECT_EQ(FormatTick(250, 50), "250");
  // A narrow range far from 0: every label differs.
  const Ticks narrow = NiceTicks(0.5, 0.50006, 4);
  ASSERT_GE(narrow.values.size(), 3u);
  std::set<std::string> labels;
  for (double v : narrow.values) labels.insert(FormatTick(v, narrow.step));
  EXPECT_EQ(labels.size(), narrow.values.size());
  EXPECT_EQ(FormatTick(0.50002, 2e-5), "0.50002");
  EXPECT_EQ(FormatTick(1.2e-4, 2e-5), "1.2e-4");
  // Spans in the denormals or beyond double: a few ticks at most.
  const Ticks denormal = NiceTicks(0, 1e-320, 4);
  EXPECT_GE(denormal.values.size(), 1u);
  EXPECT_LE(denormal.values.size(), 11u);
  EXPECT_EQ(NiceTicks(-1e308, 1e308, 4).values.size(), 1u);
}

// ---------------------------------------------------------------------------
// The csv.
// ---------------------------------------------------------------------------

TEST(CsvTest, ReadsColumnsAndNaN) {
  ASSERT_OK_AND_ASSIGN(MetricsTable table,
                       ParseMetricsCsv("update,loss\n1,nan\n2,0.5\n", "m"));
  EXPECT_THAT(table.columns, ElementsAre("update", "loss"));
  EXPECT_EQ(table.rows, 2);
  EXPECT_EQ(table.skipped_lines, 0);
  ASSERT_NE(table.Column("loss"), nullptr);
  EXPECT_TRUE(std::isnan((*table.Column("loss"))[0]));
  EXPECT_EQ((*table.Column("loss"))[1], 0.5);
  EXPECT_EQ(table.Column("entropy"), nullptr);
}

TEST(CsvTest, IgnoresAPartialLastLineAndCrLf) {
  ASSERT_OK_AND_ASSIGN(MetricsTable table,
                       ParseMetricsCsv("update,loss\r\n1,2\r\n2,3\r\n3,", "m"));
  EXPECT_EQ(table.rows, 2);
  EXPECT_EQ(table.skipped_lines, 1);
  EXPECT_THAT(table.first_skipped, HasSubstr("line 4"));
  // A truncated number in the last field fails to parse too ("1e").
  ASSERT_OK_AND_ASSIGN(table, ParseMetricsCsv("a,b\n1,2\n3,1e", "m"));
  EXPECT_EQ(table.rows, 1);
  // So does one that still parses ("0.65" cut to "0.6"): no line end.
  ASSERT_OK_AND_ASSIGN(table, ParseMetricsCsv("a,b\n1,2\n3,0.6", "m"));
  EXPECT_EQ(table.rows, 1);
  EXPECT_THAT(table.first_skipped, HasSubstr("partial last line"));
}

TEST(CsvTest, SkipsALineARestartAppendedTo) {
  // The crash's partial row "3,4" and the resumed run's "3,5" on one line.
  ASSERT_OK_AND_ASSIGN(MetricsTable table,
                       ParseMetricsCsv("u,v\n1,1\n2,2\n3,43,5\n4,6\n", "m"));
  EXPECT_EQ(table.rows, 3);
  EXPECT_EQ(table.skipped_lines, 1);
  EXPECT_THAT(table.first_skipped, HasSubstr("3 of 2 values"));
}

TEST(CsvTest, BadHeadersAreErrors) {
  EXPECT_THAT(ParseMetricsCsv("", "m.csv"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("empty")));
  EXPECT_THAT(
      ParseMetricsCsv("1,2\n3,4\n", "m.csv"),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("not a header")));
  EXPECT_THAT(ParseMetricsCsv("a,,b\n", "m.csv"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("column 2 has no name")));
  EXPECT_THAT(ParseMetricsCsv("a,b,a\n", "m.csv"),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("twice")));
  EXPECT_THAT(ParseMetricsCsv("a,b\nx,y\nz,w\n", "m.csv"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("m.csv: no line after the header parses")));
  // A header alone is a run before its first update: fine.
  ASSERT_OK_AND_ASSIGN(MetricsTable table, ParseMetricsCsv("a,b\n", "m"));
  EXPECT_EQ(table.rows, 0);
}

TEST(CsvTest, FindsTheFileOfARunFolder) {
  const std::string dir = TempDir("find");
  EXPECT_THAT(FindMetricsCsv(dir + "/nope"),
              StatusIs(absl::StatusCode::kNotFound));
  EXPECT_THAT(FindMetricsCsv(dir), StatusIs(absl::StatusCode::kNotFound,
                                            HasSubstr("learner/metrics.csv")));
  std::filesystem::create_directories(dir + "/learner");
  WriteFile(dir + "/learner/metrics.csv", "a\n1\n");
  EXPECT_THAT(FindMetricsCsv(dir), IsOkAndHolds(dir + "/learner/metrics.csv"));
  WriteFile(dir + "/metrics.csv", "a\n1\n");
  EXPECT_THAT(FindMetricsCsv(dir), IsOkAndHolds(dir + "/metrics.csv"));
  EXPECT_THAT(FindMetricsCsv(dir + "/learner/metrics.csv"),
              IsOkAndHolds(dir + "/learner/metrics.csv"));
  EXPECT_THAT(ReadMetricsCsv(dir + "/missing.csv"),
              StatusIs(absl::StatusCode::kNotFound, HasSubstr("missing.csv")));
}

// ---------------------------------------------------------------------------
// Panels and rendering.
// ---------------------------------------------------------------------------

std::vector<std::string> Titles(const std::vector<PanelSpec>& panels) {
  std::vector<std::string> titles;
  for (const PanelSpec& p : panels) titles.push_back(p.title);
  return titles;
}

TEST(PanelsTest, FollowTheColumnsPresent) {
  ASSERT_OK_AND_ASSIGN(MetricsTable local,
                       ParseMetricsCsv(TrainLocalCsv(5), "m"));
  EXPECT_THAT(Titles(ChoosePanels(local)),
              ElementsAre("Episode return", "Episode length", "Win rate",
                          "Ice, water / episode", "Policy loss", "Value loss",
                          "Entropy", "Approx KL", "Clip fraction",
                          "Steps / second", "Learning rate"));
  ASSERT_OK_AND_ASSIGN(MetricsTable learner,
                       ParseMetricsCsv(LearnerCsv(40), "m"));
  const std::vector<PanelSpec> panels = ChoosePanels(learner);
  EXPECT_THAT(Titles(panels), ::testing::Contains("Policy lag"));
  EXPECT_THAT(Titles(panels), ::testing::Contains("Dropped segments"));
  const PanelSpec& win = panels[2];
  ASSERT_EQ(win.series.size(), 3u);
  EXPECT_EQ(win.series[1].label, "vs idle");
  EXPECT_EQ(win.series[1].low_column, "eval_idle_low");
  EXPECT_EQ(win.series[2].label, "vs ice_miner");
  EXPECT_EQ(win.series[2].high_column, "eval_ice_miner_high");
  EXPECT_TRUE(win.unit_range);
  // Unknown columns get no panel; the league's columns get two.
  ASSERT_OK_AND_ASSIGN(
      MetricsTable other,
      ParseMetricsCsv(
          "update,league_top_expose,league_pool_size,foo\n1,2,3,4\n", "m"));
  EXPECT_THAT(Titles(ChoosePanels(other)),
              ElementsAre("League rating (mu-3sd)", "League pool"));
  // Behaviour cloning's metrics_bc.csv.
  ASSERT_OK_AND_ASSIGN(
      MetricsTable bc,
      ParseMetricsCsv("epoch,bc_train_loss,bc_heldout_loss,bc_heldout_type_"
                      "accuracy,bc_seconds,bc_train_turns,bc_student_turns,bc_"
                      "student_survival\n0,nan,1.7,0.1,8,100,nan,nan\n1,0.8,"
                      "0.7,0.8,200,100,nan,nan\n2,0.6,0.6,0.85,400,120,353,0."
                      "1\n",
                      "m"));
  EXPECT_THAT(Titles(ChoosePanels(bc)),
              ElementsAre("BC loss", "BC type accuracy",
                          "DAgger student survival", "DAgger student turns"));
  // Validation columns: drawn where they hold numbers (here the iterate's;
  // the average's are all nan, as without bc.ema_decay).
  ASSERT_OK_AND_ASSIGN(
      MetricsTable validated,
      ParseMetricsCsv("epoch,bc_train_loss,bc_validation_win_rate,bc_"
                      "validation_survival,bc_average_validation_win_rate,bc_"
                      "average_validation_survival\n0,nan,nan,nan,nan,nan\n1,"
                      "0.8,0.5,0.75,nan,nan\n",
                      "m"));
  const std::vector<PanelSpec> validated_panels = ChoosePanels(validated);
  EXPECT_THAT(Titles(validated_panels),
              ElementsAre("BC loss", "BC validation win rate",
                          "BC validation survival"));
  ASSERT_EQ(validated_panels[1].series.size(), 1u);
  EXPECT_EQ(validated_panels[1].series[0].column, "bc_validation_win_rate");
  ASSERT_OK_AND_ASSIGN(
      MetricsTable unvalidated,
      ParseMetricsCsv("epoch,bc_train_loss,bc_validation_win_rate\n1,0.8,"
                      "nan\n",
                      "m"));
  EXPECT_THAT(Titles(ChoosePanels(unvalidated)), ElementsAre("BC loss"));
  ASSERT_OK_AND_ASSIGN(MetricsTable unknown,
                       ParseMetricsCsv("update,foo\n1,2\n", "m"));
  EXPECT_THAT(Titles(ChoosePanels(unknown)), ::testing::IsEmpty());
}

TEST(RenderTest, DrawsEverySeriesAtTheRequestedSize) {
  ASSERT_OK_AND_ASSIGN(MetricsTable table,
                       ParseMetricsCsv(LearnerCsv(400), "m"));
  CurveOptions options;
  options.width = 900;
  options.height = 600;
  options.title = "runs/test";
  ASSERT_OK_AND_ASSIGN(Canvas canvas, RenderCurves(table, options));
  const Image image = DecodePng(canvas.EncodePng());
  ASSERT_EQ(image.width, 900);
  ASSERT_EQ(image.height, 600);
  EXPECT_GT(CountDistinctColours(image), 15);
  int non_white = 0;
  for (size_t i = 0; i < image.rgb.size(); i += 3) {
    non_white += image.rgb[i] != 255 || image.rgb[i + 1] != 255 ||
                 image.rgb[i + 2] != 255;
  }
  EXPECT_GT(non_white, 900 * 600 / 20);
  // The first three series colours (the win-rate panel has three).
  for (int i = 0; i < 3; ++i) {
    EXPECT_GT(CountPixels(image, SeriesColor(i)), 50) << "series " << i;
  }
}

TEST(RenderTest, EmptyConstantAndNaNColumnsRender) {
  // A header only; a constant column; an all-NaN column; one row.
  for (const std::string& csv :
       {std::string("update,env_steps,entropy,value_loss\n"),
        std::string("update,entropy,value_loss\n1,2,nan\n"),
        std::string("update,entropy,value_loss\n1,2,nan\n2,2,nan\n3,2,nan\n"),
        std::string("update,episode_return\n1,0\n2,0\n")}) {
    ASSERT_OK_AND_ASSIGN(MetricsTable table, ParseMetricsCsv(csv, "m"));
    CurveOptions options;
    options.width = 640;
    options.height = 400;
    ASSERT_OK_AND_ASSIGN(Canvas canvas, RenderCurves(table, options));
    const Image image = DecodePng(canvas.EncodePng());
    EXPECT_EQ(image.width, 640) << csv;
    EXPECT_GT(CountDistinctColours(image), 2) << csv;
  }
}

// metrics_bc.csv has neither env_steps nor update: its epochs are the x axis
// (the same values under another name are plotted by row, 1, 2, 3, with
// other tick labels than the epochs 0, 10, 20).
TEST(RenderTest, BehaviourCloningEpochsAreTheXAxis) {
  auto render = [](const std::string& x_column) {
    absl::StatusOr<MetricsTable> table = ParseMetricsCsv(
        x_column +
            ",bc_train_loss,bc_heldout_loss\n0,nan,1.7\n10,0.8,0.7\n"
            "20,0.6,0.6\n",
        "m");
    EXPECT_TRUE(table.ok()) << table.status();
    absl::StatusOr<Canvas> canvas = RenderCurves(*table, CurveOptions());
    EXPECT_TRUE(canvas.ok()) << canvas.status();
    return canvas->EncodePng();
  };
  const std::string by_epoch = render("epoch");
  EXPECT_GT(CountDistinctColours(DecodePng(by_epoch)), 2);
  EXPECT_NE(by_epoch, render("not_an_axis"));
}

TEST(RenderTest, RejectsBadSizesAndAMissingXColumn) {
  ASSERT_OK_AND_ASSIGN(MetricsTable table,
                       ParseMetricsCsv("update,entropy\n1,2\n", "m"));
  CurveOptions options;
  options.width = 10;
  EXPECT_THAT(RenderCurves(table, options),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("size")));
  options = {};
  options.x_axis = XAxis::kEnvSteps;
  EXPECT_THAT(
      RenderCurves(table, options),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("env_steps")));
}

// ---------------------------------------------------------------------------
// The binary.
// ---------------------------------------------------------------------------

struct PlotRun {
  int exit_code = -1;
  std::string output;  // stdout and stderr
};

PlotRun RunPlot(const std::vector<std::string>& args) {
  std::string command = LUXRL_PLOT_BIN;
  for (const std::string& arg : args) command += " '" + arg + "'";
  command += " 2>&1";
  PlotRun run;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return run;
  char buffer[4096];
  size_t n;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) {
    run.output.append(buffer, n);
  }
  const int status = pclose(pipe);
  run.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

TEST(LuxrlPlotTest, WritesCurvesOfALaunchRunFolder) {
  const std::string dir = TempDir("launch");
  std::filesystem::create_directories(dir + "/learner");
  // A partial last line, as a crash leaves it.
  WriteFile(dir + "/learner/metrics.csv", LearnerCsv(120) + "121,30");
  const PlotRun run = RunPlot({dir, "--width", "800", "--height=500"});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_THAT(run.output, HasSubstr(dir + "/curves.png"));
  EXPECT_THAT(run.output, HasSubstr("120 rows"));
  EXPECT_THAT(run.output, HasSubstr("skipped 1"));
  const Image image = DecodePng(ReadFile(dir + "/curves.png"));
  EXPECT_EQ(image.width, 800);
  EXPECT_EQ(image.height, 500);
  EXPECT_GT(CountDistinctColours(image), 20);
}

TEST(LuxrlPlotTest, TakesACsvFileAndAnOutputPath) {
  const std::string dir = TempDir("csv");
  WriteFile(dir + "/metrics.csv", TrainLocalCsv(30));
  PlotRun run = RunPlot({dir + "/metrics.csv", "--x", "update"});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  EXPECT_TRUE(std::filesystem::exists(dir + "/curves.png"));
  run = RunPlot({dir, "-o", dir + "/other.png"});
  ASSERT_EQ(run.exit_code, 0) << run.output;
  const Image image = DecodePng(ReadFile(dir + "/other.png"));
  EXPECT_EQ(image.width, 1500);
  EXPECT_EQ(image.height, 1000);
}

TEST(LuxrlPlotTest, BadInputFailsWithAMessage) {
  const std::string dir = TempDir("bad");
  PlotRun run = RunPlot({dir});
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr("has no metrics.csv"));
  WriteFile(dir + "/metrics.csv", "1,2,3\n4,5,6\n");
  run = RunPlot({dir});
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr("not a header"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/curves.png"));
  WriteFile(dir + "/metrics.csv", "update,entropy\n1,2\n");
  run = RunPlot({dir, "-o", dir + "/no/such/folder/c.png"});
  EXPECT_EQ(run.exit_code, 1);
  EXPECT_THAT(run.output, HasSubstr("c.png"));
  run = RunPlot({dir, "--width", "wide"});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_THAT(run.output, HasSubstr("--width needs a number"));
  run = RunPlot({dir, "--x", "time"});
  EXPECT_EQ(run.exit_code, 2);
  run = RunPlot({});
  EXPECT_EQ(run.exit_code, 2);
  EXPECT_THAT(run.output, HasSubstr("usage:"));
  run = RunPlot({"--help"});
  EXPECT_EQ(run.exit_code, 0);
  EXPECT_THAT(run.output, HasSubstr("usage:"));
}

}  // namespace
}  // namespace luxrl::plot
