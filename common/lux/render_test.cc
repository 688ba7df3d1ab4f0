#include "common/lux/render.h"

#include <cstdint>
#include <fstream>
#include <iterator>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/lux/config.h"
#include "common/lux/game.h"
#include "common/lux/mapgen.h"
#include "common/lux/state.h"
#include "common/lux/testing/gzip_files.h"
#include "common/lux/testing/random_game.h"
#include "common/lux/testing/state_builder.h"
#include "common/util/png_writer.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {

// For readable failure messages (found by argument-dependent lookup, hence
// outside the anonymous namespace).
void PrintTo(const Rgb& c, std::ostream* os) {
  *os << "{" << int{c.r} << ", " << int{c.g} << ", " << int{c.b} << "}";
}

namespace {

using ::luxrl::lux::testing::StateBuilder;

// The pixel in the middle of cell (x, y).
Rgb CellCentre(const std::vector<uint8_t>& rgb, int size, int scale, int x,
               int y) {
  return PixelAt(rgb, size * scale, x * scale + scale / 2,
                 y * scale + scale / 2);
}

// The top-left pixel of cell (x, y): outside any unit's square when scale >= 8
// (units keep a margin), on a factory's outline when the cell is the
// footprint's top-left one.
Rgb CellCorner(const std::vector<uint8_t>& rgb, int size, int scale, int x,
               int y) {
  return PixelAt(rgb, size * scale, x * scale, y * scale);
}

// Whether every pixel of cell (x, y) is the same in both images.
bool SameCell(const std::vector<uint8_t>& a, const std::vector<uint8_t>& b,
              int size, int scale, int x, int y) {
  const int w = size * scale;
  for (int py = y * scale; py < (y + 1) * scale; ++py) {
    for (int px = x * scale; px < (x + 1) * scale; ++px) {
      if (!(PixelAt(a, w, px, py) == PixelAt(b, w, px, py))) return false;
    }
  }
  return true;
}

std::string ReadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(RenderTest, BoardHasSizeAndTerrainColours) {
  Board b = Board::Empty(6, 1);
  b.ice[b.Index(1, 2)] = 1;
  b.ore[b.Index(3, 0)] = 1;
  b.rubble[b.Index(4, 5)] = 100;
  for (int scale : {1, 3, 8}) {
    const std::vector<uint8_t> rgb = DrawBoardRgb(b, scale);
    ASSERT_EQ(rgb.size(), size_t{6} * scale * 6 * scale * 3);
    EXPECT_EQ(CellCentre(rgb, 6, scale, 1, 2), (Rgb{60, 170, 255}));
    EXPECT_EQ(CellCentre(rgb, 6, scale, 3, 0), (Rgb{230, 190, 40}));
    EXPECT_EQ(CellCentre(rgb, 6, scale, 4, 5), (Rgb{75, 55, 35}));
    EXPECT_EQ(CellCentre(rgb, 6, scale, 0, 0), (Rgb{235, 215, 185}));
    // x runs to the right, y down: (1, 2) is ice, (2, 1) is not.
    EXPECT_EQ(CellCentre(rgb, 6, scale, 2, 1), (Rgb{235, 215, 185}));
  }
}

TEST(RenderTest, StateWithoutPiecesIsTheBoard) {
  ASSERT_OK_AND_ASSIGN(GeneratedMap m, GenerateMap(EnvConfig{}, 42));
  ASSERT_OK_AND_ASSIGN(Game game, Game::FromBoard(EnvConfig{}, m.board));
  EXPECT_EQ(DrawStateRgb(game.state(), 4), DrawBoardRgb(m.board, 4));
}

TEST(RenderTest, FactoriesUnitsAndLichenInTeamColours) {
  constexpr int kSize = 12, kScale = 8;
  StateBuilder builder(kSize, /*turn=*/10);
  const int32_t f0 = builder.AddFactory(0, 2, 2);
  const int32_t f1 = builder.AddFactory(1, 8, 8);
  builder.AddUnit(1, UnitType::kHeavy, 5, 5, /*power=*/100);
  builder.AddUnit(0, UnitType::kLight, 5, 9, /*power=*/50);
  builder.AddUnit(0, UnitType::kLight, 2, 2, /*power=*/50);  // on its factory
  builder.SetLichen(2, 5, 100, f0);
  builder.SetLichen(3, 5, 10, f0);
  builder.SetLichen(8, 5, 50, f1);
  builder.SetRubble(10, 1, 40);
  const State& state = builder.state();
  const std::vector<uint8_t> board = DrawBoardRgb(state.board, kScale);
  const std::vector<uint8_t> frame = DrawStateRgb(state, kScale);
  ASSERT_EQ(frame.size(), board.size());
  const Rgb red = kTeamColors[0], purple = kTeamColors[1];

  // Factories: the footprint in the team colour, a darker outline.
  EXPECT_EQ(CellCentre(frame, kSize, kScale, 1, 3), red);
  EXPECT_EQ(CellCentre(frame, kSize, kScale, 9, 7), purple);
  const Rgb outline = CellCorner(frame, kSize, kScale, 7, 7);
  EXPECT_LT(outline.r, purple.r);
  EXPECT_LT(outline.b, purple.b);
  // Units: the team colour in the middle, the terrain in the cell's corner.
  EXPECT_EQ(CellCentre(frame, kSize, kScale, 5, 5), purple);
  EXPECT_EQ(CellCorner(frame, kSize, kScale, 5, 5),
            CellCorner(board, kSize, kScale, 5, 5));
  EXPECT_EQ(CellCentre(frame, kSize, kScale, 5, 9), red);
  // A heavy covers more of its cell than a light.
  const int w = kSize * kScale;
  EXPECT_EQ(PixelAt(frame, w, 5 * kScale + 1, 5 * kScale + 1),
            (Rgb{255, 255, 255}));
  EXPECT_EQ(PixelAt(frame, w, 5 * kScale + 1, 9 * kScale + 1),
            PixelAt(board, w, 5 * kScale + 1, 9 * kScale + 1));
  // A unit on its own factory: white frame between the two reds.
  EXPECT_EQ(CellCentre(frame, kSize, kScale, 2, 2), red);
  EXPECT_EQ(PixelAt(frame, w, 2 * kScale + 2, 2 * kScale + 2),
            (Rgb{255, 255, 255}));

  // Lichen: tinted by the owner, more lichen closer to the team colour.
  const Rgb sand = CellCentre(board, kSize, kScale, 2, 5);
  const Rgb full = CellCentre(frame, kSize, kScale, 2, 5);
  const Rgb little = CellCentre(frame, kSize, kScale, 3, 5);
  EXPECT_GT(little.r - little.g, sand.r - sand.g);
  EXPECT_GT(full.r - full.g, little.r - little.g);
  const Rgb violet = CellCentre(frame, kSize, kScale, 8, 5);
  EXPECT_GT(violet.b, violet.g);

  // Everywhere else the frame is the board.
  for (int x = 0; x < kSize; ++x) {
    for (int y = 0; y < kSize; ++y) {
      const int i = state.board.Index(x, y);
      const bool piece = state.board.factory_occupancy[i] >= 0 ||
                         state.board.lichen[i] > 0 || (x == 5 && y == 5) ||
                         (x == 5 && y == 9);
      EXPECT_EQ(SameCell(frame, board, kSize, kScale, x, y), !piece)
          << "cell " << x << "," << y;
    }
  }
}

TEST(RenderTest, SmallScalesKeepTheTeamColour) {
  StateBuilder builder(8, /*turn=*/0);
  builder.AddFactory(1, 4, 4);
  builder.AddUnit(0, UnitType::kLight, 1, 1, 50);
  builder.AddUnit(0, UnitType::kHeavy, 6, 1, 50);
  for (int scale : {1, 2, 3}) {
    const std::vector<uint8_t> frame = DrawStateRgb(builder.state(), scale);
    ASSERT_EQ(frame.size(), size_t{8} * scale * 8 * scale * 3);
    EXPECT_EQ(CellCentre(frame, 8, scale, 4, 4), kTeamColors[1]) << scale;
    EXPECT_EQ(CellCentre(frame, 8, scale, 1, 1), kTeamColors[0]) << scale;
    EXPECT_EQ(CellCentre(frame, 8, scale, 6, 1), kTeamColors[0]) << scale;
  }
}

TEST(RenderTest, FrameOfARandomGame) {
  testing::RandomGameOptions options;
  options.max_steps = 200;
  const State state =
      testing::RunRandomGame(EnvConfig{}, /*seed=*/3, options).final_state;
  ASSERT_GT(state.units[0].size() + state.units[1].size(), 0u);
  constexpr int kScale = 8;
  const int size = state.board.size;
  const std::vector<uint8_t> board = DrawBoardRgb(state.board, kScale);
  const std::vector<uint8_t> frame = DrawStateRgb(state, kScale);
  std::vector<int> unit_team(state.board.NumCells(), -1);
  for (int p = 0; p < kNumPlayers; ++p) {
    for (const Unit& u : state.units[p]) {
      unit_team[state.board.Index(u.pos)] = p;
      EXPECT_EQ(CellCentre(frame, size, kScale, u.pos.x, u.pos.y),
                kTeamColors[p]);
    }
    for (const Factory& f : state.factories[p]) {
      // The footprint's top-left corner is outline, never under a unit.
      EXPECT_NE(CellCorner(frame, size, kScale, f.pos.x - 1, f.pos.y - 1),
                CellCorner(board, size, kScale, f.pos.x - 1, f.pos.y - 1));
    }
  }
  for (int x = 0; x < size; ++x) {
    for (int y = 0; y < size; ++y) {
      const int i = state.board.Index(x, y);
      const bool piece = state.board.factory_occupancy[i] >= 0 ||
                         state.board.lichen[i] > 0 || unit_team[i] >= 0;
      EXPECT_EQ(SameCell(frame, board, size, kScale, x, y), !piece)
          << "cell " << x << "," << y;
    }
  }
}

TEST(RenderTest, WritesPngFiles) {
  testing::ScopedTestFolder folder;
  StateBuilder builder(10, /*turn=*/5);
  builder.AddFactory(0, 3, 3);
  builder.AddUnit(1, UnitType::kHeavy, 7, 7, 100);
  const std::string path = folder.path() + "/frame.png";
  ASSERT_OK(WriteStatePng(builder.state(), path, 5));
  const std::string bytes = ReadFile(path);
  EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_EQ(bytes, EncodePng(50, 50, DrawStateRgb(builder.state(), 5)));

  const std::string board_path = folder.path() + "/board.png";
  ASSERT_OK(WriteBoardPng(builder.state().board, board_path, 2));
  EXPECT_EQ(ReadFile(board_path),
            EncodePng(20, 20, DrawBoardRgb(builder.state().board, 2)));

  EXPECT_EQ(WriteStatePng(builder.state(), path, 0).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(WriteStatePng(builder.state(), path, kMaxRenderScale + 1).code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(
      WriteStatePng(builder.state(), folder.path() + "/no/such/dir.png", 1)
          .ok());
}

}  // namespace
}  // namespace luxrl::lux
