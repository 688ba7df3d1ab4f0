// A built-in 5x7 bitmap font for the printable ASCII characters 32..126, for
// labelling pictures without a font library. Each glyph sits in a cell of
// kCellWidth x kCellHeight pixels (at scale 1): 5 columns of ink plus one of
// spacing, 7 rows above the baseline plus 2 for descenders (g, j, p, q, y,
// ','). Characters outside 32..126 draw as '?'.
#ifndef LUXRL_COMMON_PLOT_FONT_H_
#define LUXRL_COMMON_PLOT_FONT_H_

#include <string>

namespace luxrl::plot {

inline constexpr int kGlyphWidth = 5;
inline constexpr int kGlyphRows = 7;
inline constexpr int kCellWidth = 6;
inline constexpr int kCellHeight = 9;

// Whether glyph pixel (col, row) of `c` is ink; col in [0, kGlyphWidth), row
// in [0, kCellHeight) from the top of the cell. Outside those: false.
bool GlyphInk(char c, int col, int row);

// The glyph's 7 rows as ASCII art ('#' ink, '.' paper), 35 characters, and how
// many rows it is shifted down in its cell (0, or 2 for descenders).
const char* GlyphArt(char c);
int GlyphShift(char c);

// The size of `text` drawn at integer `scale` (one line; no trailing spacing
// column). Empty text is 0 wide.
int TextWidth(const std::string& text, int scale);
inline int TextHeight(int scale) { return kCellHeight * scale; }

}  // namespace luxrl::plot

#endif  // LUXRL_COMMON_PLOT_FONT_H_
