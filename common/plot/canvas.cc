#include "common/plot/canvas.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "common/plot/font.h"
#include "common/util/png_writer.h"

namespace luxrl::plot {

Rgb Lighten(Rgb color, double amount) {
  auto mix = [amount](uint8_t v) {
    return static_cast<uint8_t>(std::lround(v + (255 - v) * amount));
  };
  return {mix(color.r), mix(color.g), mix(color.b)};
}

Canvas::Canvas(int width, int height, Rgb background)
    : width_(std::max(1, width)), height_(std::max(1, height)) {
  rgb_.resize(static_cast<size_t>(width_) * height_ * 3);
  for (size_t i = 0; i < rgb_.size(); i += 3) {
    rgb_[i] = background.r;
    rgb_[i + 1] = background.g;
    rgb_[i + 2] = background.b;
  }
  ResetClip();
}

Rgb Canvas::At(int x, int y) const {
  if (x < 0 || y < 0 || x >= width_ || y >= height_) return {};
  const size_t i = (static_cast<size_t>(y) * width_ + x) * 3;
  return {rgb_[i], rgb_[i + 1], rgb_[i + 2]};
}

void Canvas::SetClip(const Rect& clip) {
  const int x0 = std::max(0, clip.x), y0 = std::max(0, clip.y);
  const int x1 = std::min(width_, clip.right());
  const int y1 = std::min(height_, clip.bottom());
  clip_ = {x0, y0, std::max(0, x1 - x0), std::max(0, y1 - y0)};
}

void Canvas::ResetClip() { clip_ = {0, 0, width_, height_}; }

void Canvas::Set(int x, int y, Rgb color) {
  if (x < clip_.x || y < clip_.y || x >= clip_.right() || y >= clip_.bottom())
    return;
  const size_t i = (static_cast<size_t>(y) * width_ + x) * 3;
  rgb_[i] = color.r;
  rgb_[i + 1] = color.g;
  rgb_[i + 2] = color.b;
}

void Canvas::Blend(int x, int y, Rgb color, double alpha) {
  if (x < clip_.x || y < clip_.y || x >= clip_.right() || y >= clip_.bottom())
    return;
  alpha = std::clamp(alpha, 0.0, 1.0);
  const size_t i = (static_cast<size_t>(y) * width_ + x) * 3;
  auto mix = [alpha](uint8_t under, uint8_t over) {
    return static_cast<uint8_t>(std::lround(under + (over - under) * alpha));
  };
  rgb_[i] = mix(rgb_[i], color.r);
  rgb_[i + 1] = mix(rgb_[i + 1], color.g);
  rgb_[i + 2] = mix(rgb_[i + 2], color.b);
}

// The part of `rect` inside the clip, so that a rectangle far off the
// canvas costs nothing.
Rect Canvas::Clipped(const Rect& rect) const {
  const int64_t x0 = std::max<int64_t>(rect.x, clip_.x);
  const int64_t y0 = std::max<int64_t>(rect.y, clip_.y);
  const int64_t x1 =
      std::min<int64_t>(int64_t{rect.x} + rect.width, clip_.right());
  const int64_t y1 =
      std::min<int64_t>(int64_t{rect.y} + rect.height, clip_.bottom());
  if (x1 <= x0 || y1 <= y0) return {0, 0, 0, 0};
  return {static_cast<int>(x0), static_cast<int>(y0), static_cast<int>(x1 - x0),
          static_cast<int>(y1 - y0)};
}

void Canvas::FillRect(const Rect& rect, Rgb color) {
  const Rect r = Clipped(rect);
  for (int y = r.y; y < r.bottom(); ++y) {
    for (int x = r.x; x < r.right(); ++x) Set(x, y, color);
  }
}

void Canvas::BlendRect(const Rect& rect, Rgb color, double alpha) {
  const Rect r = Clipped(rect);
  for (int y = r.y; y < r.bottom(); ++y) {
    for (int x = r.x; x < r.right(); ++x) Blend(x, y, color, alpha);
  }
}

void Canvas::StrokeRect(const Rect& rect, Rgb color) {
  if (rect.width <= 0 || rect.height <= 0) return;
  FillRect({rect.x, rect.y, rect.width, 1}, color);
  FillRect({rect.x, rect.bottom() - 1, rect.width, 1}, color);
  FillRect({rect.x, rect.y, 1, rect.height}, color);
  FillRect({rect.right() - 1, rect.y, 1, rect.height}, color);
}

void Canvas::DrawLine(double x0, double y0, double x1, double y1, Rgb color,
                      int thickness) {
  if (!std::isfinite(x0) || !std::isfinite(y0) || !std::isfinite(x1) ||
      !std::isfinite(y1)) {
    return;
  }
  thickness = std::max(1, thickness);
  // Liang-Barsky against the clip rectangle widened by the thickness, so a
  // point a million pixels off (an outlier on a clipped axis) costs nothing.
  const double lo_x = clip_.x - thickness, hi_x = clip_.right() + thickness;
  const double lo_y = clip_.y - thickness, hi_y = clip_.bottom() + thickness;
  const double dx = x1 - x0, dy = y1 - y0;
  double t0 = 0, t1 = 1;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {x0 - lo_x, hi_x - x0, y0 - lo_y, hi_y - y0};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0) {
      if (q[i] < 0) return;
      continue;
    }
    const double t = q[i] / p[i];
    if (p[i] < 0) {
      t0 = std::max(t0, t);
    } else {
      t1 = std::min(t1, t);
    }
    if (t0 > t1) return;
  }
  // Bresenham between the rounded end points; a thick line stamps a square.
  int ax = static_cast<int>(std::lround(x0 + t0 * dx));
  int ay = static_cast<int>(std::lround(y0 + t0 * dy));
  const int bx = static_cast<int>(std::lround(x0 + t1 * dx));
  const int by = static_cast<int>(std::lround(y0 + t1 * dy));
  const int step_x = ax < bx ? 1 : -1, step_y = ay < by ? 1 : -1;
  const int ddx = std::abs(bx - ax), ddy = -std::abs(by - ay);
  const int half = (thickness - 1) / 2;
  int err = ddx + ddy;
  while (true) {
    for (int oy = 0; oy < thickness; ++oy) {
      for (int ox = 0; ox < thickness; ++ox) {
        Set(ax + ox - half, ay + oy - half, color);
      }
    }
    if (ax == bx && ay == by) break;
    const int e2 = 2 * err;
    if (e2 >= ddy) {
      err += ddy;
      ax += step_x;
    }
    if (e2 <= ddx) {
      err += ddx;
      ay += step_y;
    }
  }
}

void Canvas::DrawText(int x, int y, const std::string& text, Rgb color,
                      int scale) {
  scale = std::max(1, scale);
  for (size_t i = 0; i < text.size(); ++i) {
    const int cell_x = x + static_cast<int>(i) * kCellWidth * scale;
    for (int row = 0; row < kCellHeight; ++row) {
      for (int col = 0; col < kGlyphWidth; ++col) {
        if (!GlyphInk(text[i], col, row)) continue;
        FillRect({cell_x + col * scale, y + row * scale, scale, scale}, color);
      }
    }
  }
}

std::string Canvas::EncodePng() const {
  return luxrl::EncodePng(width_, height_, rgb_);
}

absl::Status Canvas::WritePng(const std::string& path) const {
  return luxrl::WritePng(path, width_, height_, rgb_);
}

}  // namespace luxrl::plot
