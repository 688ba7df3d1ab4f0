#include "common/rl/choice_codec.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "common/util/check.h"

namespace luxrl::rl {
namespace {

constexpr int kRobotChoiceCount = kRobotActionTypes * kMoveDirections *
                                  kTransferDirections * kTransferAmounts *
                                  kTransferResources;
static_assert(kRobotChoiceCount <= (1 << kRobotChoiceBits));
static_assert(kFactoryActions <= (1 << kFactoryChoiceBits));

}  // namespace

int RobotChoiceIndex(const RobotChoice& c) {
  int index = c.type;
  index = index * kMoveDirections + c.move_direction;
  index = index * kTransferDirections + c.transfer_direction;
  index = index * kTransferAmounts + c.amount;
  index = index * kTransferResources + c.resource;
  return index;
}

RobotChoice RobotChoiceFromIndex(int index) {
  RobotChoice c;
  c.resource = static_cast<int8_t>(index % kTransferResources);
  index /= kTransferResources;
  c.amount = static_cast<int8_t>(index % kTransferAmounts);
  index /= kTransferAmounts;
  c.transfer_direction = static_cast<int8_t>(index % kTransferDirections);
  index /= kTransferDirections;
  c.move_direction = static_cast<int8_t>(index % kMoveDirections);
  index /= kMoveDirections;
  c.type = static_cast<int8_t>(index);
  return c;
}

void ChoiceWriter::Put(uint32_t value, int bits) {
  pending_ |= static_cast<uint64_t>(value) << pending_bits_;
  pending_bits_ += bits;
  bits_ += bits;
  while (pending_bits_ >= 8) {
    out_.push_back(static_cast<char>(pending_ & 0xff));
    pending_ >>= 8;
    pending_bits_ -= 8;
  }
}

void ChoiceWriter::Add(const lux::Game& game, int player, const Spec& spec,
                       const RobotChoice* robot, const int8_t* factory) {
  const lux::State& s = game.state();
  for (const lux::Unit& u : s.units[player]) {
    const RobotChoice& c = robot[spec.Cell(u.pos.x, u.pos.y)];
    const int index = RobotChoiceIndex(c);
    LUXRL_CHECK(index >= 0 && index < kRobotChoiceCount);
    Put(static_cast<uint32_t>(index), kRobotChoiceBits);
  }
  for (const lux::Factory& f : s.factories[player]) {
    const int8_t a = factory[spec.Cell(f.pos.x, f.pos.y)];
    LUXRL_CHECK(a >= 0 && a < kFactoryActions);
    Put(static_cast<uint32_t>(a), kFactoryChoiceBits);
  }
}

std::string ChoiceWriter::Finish() {
  if (pending_bits_ > 0) {
    out_.push_back(static_cast<char>(pending_ & 0xff));
    pending_ = 0;
    pending_bits_ = 0;
  }
  return std::move(out_);
}

bool ChoiceReader::Get(int bits, uint32_t& value) {
  while (pending_bits_ < bits) {
    if (pos_ >= in_.size()) return false;
    pending_ |= static_cast<uint64_t>(static_cast<uint8_t>(in_[pos_++]))
                << pending_bits_;
    pending_bits_ += 8;
  }
  value = static_cast<uint32_t>(pending_ & ((uint64_t{1} << bits) - 1));
  pending_ >>= bits;
  pending_bits_ -= bits;
  return true;
}

absl::Status ChoiceReader::Read(const lux::Game& game, int player,
                                const Spec& spec, RobotChoice* robot,
                                int8_t* factory) {
  std::fill(robot, robot + spec.num_cells(), RobotChoice{});
  std::fill(factory, factory + spec.num_cells(), int8_t{kFactoryNoop});
  const lux::State& s = game.state();
  for (const lux::Unit& u : s.units[player]) {
    uint32_t index = 0;
    if (!Get(kRobotChoiceBits, index)) {
      return absl::DataLossError("choices end early (a robot's)");
    }
    if (index >= static_cast<uint32_t>(kRobotChoiceCount)) {
      return absl::DataLossError(
          absl::StrCat("robot choice index ", index, " out of range"));
    }
    robot[spec.Cell(u.pos.x, u.pos.y)] =
        RobotChoiceFromIndex(static_cast<int>(index));
  }
  for (const lux::Factory& f : s.factories[player]) {
    uint32_t a = 0;
    if (!Get(kFactoryChoiceBits, a)) {
      return absl::DataLossError("choices end early (a factory's)");
    }
    factory[spec.Cell(f.pos.x, f.pos.y)] = static_cast<int8_t>(a);
  }
  return absl::OkStatus();
}

absl::Status ChoiceReader::Finish() {
  if (pos_ != in_.size() || pending_bits_ >= 8 || pending_ != 0) {
    return absl::DataLossError(absl::StrCat(
        "choices: ", in_.size() - pos_, " bytes left after the last step"));
  }
  return absl::OkStatus();
}

}  // namespace luxrl::rl
