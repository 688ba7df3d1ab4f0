// An 8-bit RGB raster for drawing charts: pixels, rectangles, clipped lines,
// alpha blending and text in the built-in font (common/plot/font.h), written
// out with common/util/png_writer.h. Coordinates are pixels from the top-left;
// everything drawn is clipped to the canvas and to the current clip rectangle.
#ifndef LUXRL_COMMON_PLOT_CANVAS_H_
#define LUXRL_COMMON_PLOT_CANVAS_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"

namespace luxrl::plot {

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb& o) const {
    return r == o.r && g == o.g && b == o.b;
  }
  bool operator!=(const Rgb& o) const { return !(*this == o); }
};

// `color` mixed with white: amount 0 is `color`, 1 is white.
Rgb Lighten(Rgb color, double amount);

struct Rect {
  int x = 0, y = 0, width = 0, height = 0;
  int right() const { return x + width; }    // one past the last column
  int bottom() const { return y + height; }  // one past the last row
};

class Canvas {
 public:
  // A width x height canvas (each at least 1) filled with `background`.
  Canvas(int width, int height, Rgb background);

  int width() const { return width_; }
  int height() const { return height_; }
  // Row-major RGB bytes, as WritePng takes them.
  const std::vector<uint8_t>& rgb() const { return rgb_; }
  Rgb At(int x, int y) const;  // black outside the canvas

  // Limits drawing to `clip` (intersected with the canvas) until ResetClip.
  void SetClip(const Rect& clip);
  void ResetClip();

  void Set(int x, int y, Rgb color);
  // Mixes `color` into the pixel with weight alpha in [0, 1].
  void Blend(int x, int y, Rgb color, double alpha);
  void FillRect(const Rect& rect, Rgb color);
  void BlendRect(const Rect& rect, Rgb color, double alpha);
  // The outline, one pixel wide, inside `rect`.
  void StrokeRect(const Rect& rect, Rgb color);
  // A straight line between two points in pixel coordinates (any values,
  // also far outside the canvas: the segment is clipped before it is drawn),
  // `thickness` pixels wide.
  void DrawLine(double x0, double y0, double x1, double y1, Rgb color,
                int thickness = 1);
  // `text` with its cell's top-left at (x, y), glyphs scaled by `scale`.
  void DrawText(int x, int y, const std::string& text, Rgb color,
                int scale = 1);

  std::string EncodePng() const;
  absl::Status WritePng(const std::string& path) const;

 private:
  Rect Clipped(const Rect& rect) const;
  int width_, height_;
  Rect clip_;
  std::vector<uint8_t> rgb_;
};

}  // namespace luxrl::plot

#endif  // LUXRL_COMMON_PLOT_CANVAS_H_
