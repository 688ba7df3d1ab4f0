// Compact per-step choices for the wire (lockstep replay): of a network
// side's per-cell choices only the cells that hold one of its robots or
// factory centres matter, and a process that replays the game knows those
// cells from the state. So a step is packed as, in the state's order (units
// then factories of that player), 11 bits per robot (the mixed-radix index of
// its 5 components, [6, 4, 5, 4, 3] = 1,440 values) and 2 bits per factory,
// bit-packed across steps and sides into one byte string.
//
// Thread-safety: value types, one thread each.
#ifndef LUXRL_COMMON_RL_CHOICE_CODEC_H_
#define LUXRL_COMMON_RL_CHOICE_CODEC_H_

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "common/lux/game.h"
#include "common/rl/actions.h"
#include "common/rl/spec.h"

namespace luxrl::rl {

inline constexpr int kRobotChoiceBits = 11;
inline constexpr int kFactoryChoiceBits = 2;

// The mixed-radix index of a choice (components in range) and back.
int RobotChoiceIndex(const RobotChoice& choice);
RobotChoice RobotChoiceFromIndex(int index);  // index in [0, 1440)

class ChoiceWriter {
 public:
  // Appends `player`'s choices in `game`: robot[cell] and factory[cell] are
  // that player's per-cell buffers (spec.num_cells() each). Components must
  // be in range (BatchedEnv::Step's contract).
  void Add(const lux::Game& game, int player, const Spec& spec,
           const RobotChoice* robot, const int8_t* factory);
  // The packed bytes (the last byte zero-padded).
  std::string Finish();
  int64_t bits() const { return bits_; }

 private:
  void Put(uint32_t value, int bits);
  std::string out_;
  uint64_t pending_ = 0;
  int pending_bits_ = 0;
  int64_t bits_ = 0;
};

class ChoiceReader {
 public:
  explicit ChoiceReader(std::string_view bytes) : in_(bytes) {}
  // Fills all spec.num_cells() entries of robot[] and factory[] for `player`
  // in `game`: its robots' and factories' cells from the stream, every other
  // cell NOOP. DataLoss when the stream ends early or holds an index out of
  // range.
  absl::Status Read(const lux::Game& game, int player, const Spec& spec,
                    RobotChoice* robot, int8_t* factory);
  // DataLoss unless only zero padding (< 8 bits) is left.
  absl::Status Finish();

 private:
  bool Get(int bits, uint32_t& value);
  std::string_view in_;
  size_t pos_ = 0;
  uint64_t pending_ = 0;
  int pending_bits_ = 0;
};

}  // namespace luxrl::rl

#endif  // LUXRL_COMMON_RL_CHOICE_CODEC_H_
