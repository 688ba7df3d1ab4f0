// The RL problem's shapes, in one place: the observation feature planes (by
// name, from the run configuration), the per-cell action layout of the paper's
// pixel-to-pixel policy, and the derived sizes of every buffer. Everything
// downstream (features, masks, decoding, batched env, the network, transport)
// reads them from a `Spec` (the map size comes from the engine's
// lux::EnvConfig). The one exception is nn::ModelShape, whose field defaults
// describe the paper's input (17 planes, 48x48) and which config::ModelShapeOf
// always sets from the Spec. Immutable after creation; thread-safe.
#ifndef LUXRL_COMMON_RL_SPEC_H_
#define LUXRL_COMMON_RL_SPEC_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace luxrl::rl {

// Observation planes. The first 17 are the paper's Table 1 (the default feature
// set); the rest are optional extras selectable by name. Values are from the
// point of view of the observing player: own things positive, the opponent's
// negative. The table of names, values and normalisations is `PlaneTable()`
// (and the README).
enum class Plane : uint8_t {
  // Paper, Table 1.
  kIsDay,
  kRubble,
  kOre,
  kIce,
  kLichen,
  kIsResource,
  kLightUnits,
  kHeavyUnits,
  kUnitIce,
  kUnitOre,
  kUnitPower,
  kUnitOnFactory,
  kFactories,
  kFactoryIce,
  kFactoryOre,
  kFactoryWater,
  kFactoryMetal,
  // Extras of the published code's 22-plane set.
  kUnitHasIce,
  kUnitHasOre,
  kFactoryHasIce,
  kFactoryHasOre,
  kFactoryWillSurvive,
  // Further extras.
  kTurnProgress,
  kDayCountdown,
  kOwnLichenStrain,  // lichen of own strains (+), the opponent's (-), /100
  kTeamWaterTotal,   // own minus opponent water in factories, broadcast, /1000
  kTeamMetalTotal,
  kTeamUnitCount,  // own minus opponent robots, broadcast, /50
  kQueueHeadType,  // robot's queue front: (type + 1) / 6, 0 when empty, sign by
                   // owner
  kQueueHeadDirection,    // queue front direction / 4
  kOwnFactoryCount,       // own factories, broadcast, /5
  kOpponentFactoryCount,  // minus the opponent's factories, broadcast, /5
  kCount,
};

struct PlaneInfo {
  Plane plane;
  std::string_view name;   // config name, e.g. "rubble"
  std::string_view value;  // what the plane holds
  std::string_view scale;  // the normalisation
};

// One row per plane, in enum order.
const std::vector<PlaneInfo>& PlaneTable();

// The paper's 17 planes, in Table 1 order.
std::vector<std::string> DefaultFeatureNames();
// The published code's 22 planes (the paper's 17 plus the five "has/will"
// extras).
std::vector<std::string> PublishedFeatureNames();
// The run config's default (common/config): the paper's 17 plus
// turn_progress, own_factories and opponent_factories, the global quantities
// the return depends on most (README "Training": the critic).
std::vector<std::string> PaperPlusGlobalFeatureNames();

// Robot action per cell: MultiDiscrete [6, 4, 5, 4, 3] = 22 logits, in this
// order.
inline constexpr int kRobotActionTypes =
    6;  // NOOP, move, transfer, pickup, dig, self-destruct
inline constexpr int kMoveDirections = 4;      // up, right, down, left
inline constexpr int kTransferDirections = 5;  // center, up, right, down, left
inline constexpr int kTransferAmounts =
    4;  // 25, 50, 75, 95 % of what the robot holds
inline constexpr int kTransferResources = 3;  // ice, ore, power
inline constexpr int kRobotLogits = kRobotActionTypes + kMoveDirections +
                                    kTransferDirections + kTransferAmounts +
                                    kTransferResources;
inline constexpr int kFactoryActions =
    4;  // NOOP, build light, build heavy, water
inline constexpr int kFactoryLogits = kFactoryActions;

// Offsets of each component inside a cell's 22 robot logits (and mask bits).
enum class RobotComponent : uint8_t {
  kType,
  kMoveDirection,
  kTransferDirection,
  kAmount,
  kResource
};
inline constexpr int kNumRobotComponents = 5;
inline constexpr int kRobotComponentSize[kNumRobotComponents] = {
    kRobotActionTypes, kMoveDirections, kTransferDirections, kTransferAmounts,
    kTransferResources};
inline constexpr int kRobotComponentOffset[kNumRobotComponents] = {
    0, kRobotActionTypes, kRobotActionTypes + kMoveDirections,
    kRobotActionTypes + kMoveDirections + kTransferDirections,
    kRobotActionTypes + kMoveDirections + kTransferDirections +
        kTransferAmounts};

enum RobotActionType : int8_t {
  kRobotNoop = 0,
  kRobotMove = 1,
  kRobotTransfer = 2,
  kRobotPickup = 3,
  kRobotDig = 4,
  kRobotSelfDestruct = 5,
};
enum FactoryActionChoice : int8_t {
  kFactoryNoop = 0,
  kFactoryBuildLight = 1,
  kFactoryBuildHeavy = 2,
  kFactoryWater = 3,
};

// Choices of the action space beyond the paper's (config: env.*).
struct ActionSpaceOptions {
  // The largest transfer amount of ice and ore moves the whole cargo
  // (100 %) instead of the paper's 95 %, so that a robot can empty itself:
  // with 95 % the last unit (95 % of 1 is 0) never leaves, and a scripted
  // agent's "transfer everything" cannot be expressed. Power keeps 95 %.
  bool whole_cargo_transfers = false;
};

class Spec {
 public:
  // Validates the names (unknown or repeated names are errors) and the map
  // size.
  static absl::StatusOr<Spec> Create(
      int map_size, const std::vector<std::string>& feature_names,
      const ActionSpaceOptions& actions = {});

  int map_size() const { return map_size_; }
  int height() const { return map_size_; }
  int width() const { return map_size_; }
  int num_cells() const { return map_size_ * map_size_; }
  // The index of board cell (x, y) in per-cell buffers (planes, masks,
  // choices): row-major, y * width + x.
  int Cell(int x, int y) const { return y * map_size_ + x; }
  int num_planes() const { return static_cast<int>(planes_.size()); }
  const std::vector<Plane>& planes() const { return planes_; }
  // Index of `plane` in this feature set, or -1.
  int PlaneIndex(Plane plane) const;

  // Buffer sizes per player-step.
  int64_t obs_floats() const {
    return static_cast<int64_t>(num_planes()) * num_cells();
  }
  int64_t robot_logits() const {
    return static_cast<int64_t>(kRobotLogits) * num_cells();
  }
  int64_t factory_logits() const {
    return static_cast<int64_t>(kFactoryLogits) * num_cells();
  }

  const ActionSpaceOptions& actions() const { return actions_; }
  // Percent of what a robot holds that transfer amount choice `amount`
  // (0..kTransferAmounts-1) moves of transfer resource `resource` (0 ice,
  // 1 ore, 2 power): 25, 50, 75, then 95 (100 for ice and ore with
  // whole_cargo_transfers).
  int TransferPercent(int resource, int amount) const {
    if (amount < kTransferAmounts - 1) return 25 * (amount + 1);
    return actions_.whole_cargo_transfers && resource != 2 ? 100 : 95;
  }

 private:
  Spec(int map_size, std::vector<Plane> planes, ActionSpaceOptions actions)
      : map_size_(map_size), planes_(std::move(planes)), actions_(actions) {}
  int map_size_;
  std::vector<Plane> planes_;
  ActionSpaceOptions actions_;
};

}  // namespace luxrl::rl

#endif  // LUXRL_COMMON_RL_SPEC_H_
