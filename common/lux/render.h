// Pictures of Lux boards and game frames, for people (lux_map --png, frames of
// lux_match); not an observation encoding.
//
// Contract:
//  - Images are 8-bit RGB, 3 bytes a pixel, row-major from the top-left;
//    width = height = board.size * scale. Cell (x, y) covers the pixels
//    [x * scale, (x + 1) * scale) to the right and [y * scale, (y + 1) * scale)
//    down (x to the right, y down, as lux_map's ASCII picture).
//  - `scale` must lie in [1, kMaxRenderScale]: the Draw* functions abort
//    otherwise, the Write* functions return InvalidArgument.
//  - DrawBoardRgb draws terrain only: ice light blue, ore yellow, other cells
//    by rubble from sand (0) to dark brown (100); lichen and factories are
//    ignored.
//  - DrawStateRgb is DrawBoardRgb(state.board) with, on top, in this order:
//    lichen (the owning team's colour, see kTeamColors, blended over the
//    terrain more strongly the more lichen; owner = the team whose
//    factory_strains holds the strain, grey when none does), factories (their
//    3x3 footprint in the team colour with a darker outline) and units (a
//    centred square in the team colour with a white outline, heavy larger
//    than light, both clear of the cell's top-left pixel from scale 2 on).
//    Cells without lichen, factory or unit keep the board's pixels exactly.
//    No turn number or other text is drawn.
#ifndef LUXRL_COMMON_LUX_RENDER_H_
#define LUXRL_COMMON_LUX_RENDER_H_

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/lux/state.h"

namespace luxrl::lux {

inline constexpr int kMaxRenderScale = 64;

struct Rgb {
  uint8_t r = 0;
  uint8_t g = 0;
  uint8_t b = 0;
  bool operator==(const Rgb& o) const {
    return r == o.r && g == o.g && b == o.b;
  }
  bool operator!=(const Rgb& o) const { return !(*this == o); }
};

// Team colours (player_0 red, player_1 purple): neither is close to the ice,
// ore or rubble colours, so lichen and factories stand out from the terrain.
inline constexpr std::array<Rgb, kNumPlayers> kTeamColors = {Rgb{220, 40, 40},
                                                             Rgb{150, 50, 210}};

std::vector<uint8_t> DrawBoardRgb(const Board& board, int scale);
std::vector<uint8_t> DrawStateRgb(const State& state, int scale);

// The pixel at (px, py) of an image from the functions above, `width` pixels
// wide (for tests and callers that post-process frames).
Rgb PixelAt(const std::vector<uint8_t>& rgb, int width, int px, int py);

// DrawBoardRgb / DrawStateRgb written as a PNG file at `path`.
absl::Status WriteBoardPng(const Board& board, const std::string& path,
                           int scale);
absl::Status WriteStatePng(const State& state, const std::string& path,
                           int scale);

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_RENDER_H_
