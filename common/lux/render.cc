#include "common/lux/render.h"

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/util/check.h"
#include "common/util/png_writer.h"

namespace luxrl::lux {
namespace {

constexpr Rgb kIceColor = {60, 170, 255};
constexpr Rgb kOreColor = {230, 190, 40};
// Lichen of a strain no team owns (not in a valid state; drawn rather than
// hidden so that a broken state is visible).
constexpr Rgb kUnownedLichenColor = {120, 120, 120};
constexpr Rgb kUnitOutlineColor = {255, 255, 255};

// An image being drawn, with clipping to its bounds so callers may pass
// rectangles that reach past the edge.
class Canvas {
 public:
  Canvas(std::vector<uint8_t> rgb, int width)
      : rgb_(std::move(rgb)), width_(width) {}

  void Fill(int x0, int y0, int w, int h, Rgb c) {
    const int x1 = std::min(width_, x0 + w), y1 = std::min(width_, y0 + h);
    for (int py = std::max(0, y0); py < y1; ++py) {
      for (int px = std::max(0, x0); px < x1; ++px) Set(px, py, c);
    }
  }

  // A `w` x `h` rectangle in `fill` with a `border`-pixel frame in `outline`;
  // when the rectangle is too small for a frame with fill inside, it is all
  // `fill` (the team colour matters more than the frame).
  void FramedRect(int x0, int y0, int w, int h, int border, Rgb fill,
                  Rgb outline) {
    if (w <= 2 * border || h <= 2 * border) {
      Fill(x0, y0, w, h, fill);
      return;
    }
    Fill(x0, y0, w, h, outline);
    Fill(x0 + border, y0 + border, w - 2 * border, h - 2 * border, fill);
  }

  // Blends `c` over every pixel of the rectangle with weight `alpha`.
  void Blend(int x0, int y0, int w, int h, Rgb c, double alpha) {
    const int x1 = std::min(width_, x0 + w), y1 = std::min(width_, y0 + h);
    for (int py = std::max(0, y0); py < y1; ++py) {
      for (int px = std::max(0, x0); px < x1; ++px) {
        uint8_t* p = Pixel(px, py);
        p[0] = Mix(p[0], c.r, alpha);
        p[1] = Mix(p[1], c.g, alpha);
        p[2] = Mix(p[2], c.b, alpha);
      }
    }
  }

  std::vector<uint8_t> Release() && { return std::move(rgb_); }

 private:
  static uint8_t Mix(uint8_t under, uint8_t over, double alpha) {
    return static_cast<uint8_t>(under + (over - under) * alpha + 0.5);
  }
  uint8_t* Pixel(int px, int py) {
    return &rgb_[(static_cast<size_t>(py) * width_ + px) * 3];
  }
  void Set(int px, int py, Rgb c) {
    uint8_t* p = Pixel(px, py);
    p[0] = c.r;
    p[1] = c.g;
    p[2] = c.b;
  }

  std::vector<uint8_t> rgb_;
  int width_;
};

Rgb Darker(Rgb c) {
  return {static_cast<uint8_t>(c.r * 11 / 20),
          static_cast<uint8_t>(c.g * 11 / 20),
          static_cast<uint8_t>(c.b * 11 / 20)};
}

Rgb TerrainColor(const Board& b, int i) {
  if (b.ice[i]) return kIceColor;
  if (b.ore[i]) return kOreColor;
  // Rubble: from sand (0) to dark brown (100).
  const double t = b.rubble[i] / 100.0;
  return {static_cast<uint8_t>(235 - 160 * t),
          static_cast<uint8_t>(215 - 160 * t),
          static_cast<uint8_t>(185 - 150 * t)};
}

// The colour of a lichen strain: its owner's, found in factory_strains (which
// keeps the strains of destroyed factories, whose lichen outlives them).
Rgb StrainColor(const State& state, int32_t strain) {
  for (int p = 0; p < kNumPlayers; ++p) {
    const std::vector<int32_t>& s = state.teams[p].factory_strains;
    if (std::find(s.begin(), s.end(), strain) != s.end()) return kTeamColors[p];
  }
  return kUnownedLichenColor;
}

// Frame widths grow with the scale so that outlines stay visible on large
// pictures without swallowing small ones.
int BorderWidth(int scale) { return std::max(1, scale / 8); }

}  // namespace

std::vector<uint8_t> DrawBoardRgb(const Board& b, int scale) {
  LUXRL_CHECK(scale >= 1 && scale <= kMaxRenderScale);
  const int w = b.size * scale;
  Canvas canvas(std::vector<uint8_t>(static_cast<size_t>(w) * w * 3), w);
  for (int x = 0; x < b.size; ++x) {
    for (int y = 0; y < b.size; ++y) {
      canvas.Fill(x * scale, y * scale, scale, scale,
                  TerrainColor(b, b.Index(x, y)));
    }
  }
  return std::move(canvas).Release();
}

std::vector<uint8_t> DrawStateRgb(const State& state, int scale) {
  const Board& b = state.board;
  const int w = b.size * scale;
  Canvas canvas(DrawBoardRgb(b, scale), w);
  const int max_lichen = std::max(1, state.config.max_lichen_per_tile);
  for (int x = 0; x < b.size; ++x) {
    for (int y = 0; y < b.size; ++y) {
      const int i = b.Index(x, y);
      if (b.lichen[i] <= 0) continue;
      // Even a little lichen shows clearly; a full tile is nearly the team
      // colour but keeps a hint of the terrain.
      const double amount =
          std::min(1.0, static_cast<double>(b.lichen[i]) / max_lichen);
      canvas.Blend(x * scale, y * scale, scale, scale,
                   StrainColor(state, b.lichen_strains[i]),
                   0.3 + 0.55 * amount);
    }
  }
  const int border = BorderWidth(scale);
  for (int p = 0; p < kNumPlayers; ++p) {
    for (const Factory& f : state.factories[p]) {
      canvas.FramedRect((f.pos.x - 1) * scale, (f.pos.y - 1) * scale, 3 * scale,
                        3 * scale, border, kTeamColors[p],
                        Darker(kTeamColors[p]));
    }
  }
  // Units last: they may stand on their own factory, and the white frame
  // keeps them apart from its tiles of the same colour.
  // Both keep a margin from the cell's edge (so neighbours stay apart) and
  // are big enough for team colour inside the white frame at scale 8.
  const int heavy_side = std::max(1, scale - std::max(1, scale / 8));
  const int light_side = std::max(1, scale * 5 / 8);
  for (int p = 0; p < kNumPlayers; ++p) {
    for (const Unit& u : state.units[p]) {
      const int side = u.type == UnitType::kHeavy ? heavy_side : light_side;
      // Rounded up, so that the cell's middle pixel (scale / 2) is covered
      // even when an odd square sits in an even cell.
      const int offset = (scale - side + 1) / 2;
      canvas.FramedRect(u.pos.x * scale + offset, u.pos.y * scale + offset,
                        side, side, border, kTeamColors[p], kUnitOutlineColor);
    }
  }
  return std::move(canvas).Release();
}

Rgb PixelAt(const std::vector<uint8_t>& rgb, int width, int px, int py) {
  const uint8_t* p = &rgb[(static_cast<size_t>(py) * width + px) * 3];
  return {p[0], p[1], p[2]};
}

namespace {

absl::Status CheckScale(int scale) {
  if (scale < 1 || scale > kMaxRenderScale) {
    return absl::InvalidArgumentError(absl::StrCat(
        "picture scale must be in [1, ", kMaxRenderScale, "], got ", scale));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status WriteBoardPng(const Board& board, const std::string& path,
                           int scale) {
  if (absl::Status s = CheckScale(scale); !s.ok()) return s;
  const int w = board.size * scale;
  return WritePng(path, w, w, DrawBoardRgb(board, scale));
}

absl::Status WriteStatePng(const State& state, const std::string& path,
                           int scale) {
  if (absl::Status s = CheckScale(scale); !s.ok()) return s;
  const int w = state.board.size * scale;
  return WritePng(path, w, w, DrawStateRgb(state, scale));
}

}  // namespace luxrl::lux
