#include "common/rl/spec.h"

#include <algorithm>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace luxrl::rl {

const std::vector<PlaneInfo>& PlaneTable() {
  static const auto* table = new std::vector<PlaneInfo>{
      {Plane::kIsDay, "is_day",
       "1 when the turn about to be played is a day turn (real_env_steps % "
       "cycle_length < "
       "day_length), else 0; broadcast",
       "-"},
      {Plane::kRubble, "rubble", "rubble 0..100", "/100"},
      {Plane::kOre, "ore", "1 on ore tiles", "-"},
      {Plane::kIce, "ice", "1 on ice tiles", "-"},
      {Plane::kLichen, "lichen", "lichen 0..100 (any strain)", "/100"},
      {Plane::kIsResource, "is_resource", "1 on ice or ore tiles", "-"},
      {Plane::kLightUnits, "light_units", "+1 own light robot, -1 opponent's",
       "-"},
      {Plane::kHeavyUnits, "heavy_units", "+1 own heavy robot, -1 opponent's",
       "-"},
      {Plane::kUnitIce, "unit_ice", "robot's ice cargo, signed by owner",
       "/3000"},
      {Plane::kUnitOre, "unit_ore", "robot's ore cargo, signed by owner",
       "/3000"},
      {Plane::kUnitPower, "unit_power", "robot's power, signed by owner",
       "/1000"},
      {Plane::kUnitOnFactory, "unit_on_factory",
       "+1/-1 robot standing on a tile of its own team's factory", "-"},
      {Plane::kFactories, "factories", "+1/-1 on each factory's 3x3 footprint",
       "-"},
      {Plane::kFactoryIce, "factory_ice",
       "factory ice cargo on its 3x3, signed", "/150"},
      {Plane::kFactoryOre, "factory_ore",
       "factory ore cargo on its 3x3, signed", "/150"},
      {Plane::kFactoryWater, "factory_water",
       "factory water cargo on its 3x3, signed", "/150"},
      {Plane::kFactoryMetal, "factory_metal",
       "factory metal cargo on its 3x3, signed", "/150"},
      {Plane::kUnitHasIce, "unit_has_ice", "+1/-1 robot carrying ice", "-"},
      {Plane::kUnitHasOre, "unit_has_ore", "+1/-1 robot carrying ore", "-"},
      {Plane::kFactoryHasIce, "factory_has_ice",
       "+1/-1 on the 3x3 of a factory holding ice", "-"},
      {Plane::kFactoryHasOre, "factory_has_ore",
       "+1/-1 on the 3x3 of a factory holding ore", "-"},
      {Plane::kFactoryWillSurvive, "factory_will_survive",
       "+1/-1 on the 3x3 of a factory with water >= (max_episode_length - real "
       "turn) * "
       "factory_water_consumption (the upkeep of the remaining turns, this one "
       "included)",
       "-"},
      {Plane::kTurnProgress, "turn_progress", "real turn (>= 0), broadcast",
       "/max_episode_length"},
      {Plane::kDayCountdown, "day_countdown",
       "turns until the day/night phase flips (1..day_length or 1..night "
       "length), broadcast",
       "/cycle_length"},
      {Plane::kOwnLichenStrain, "lichen_owner",
       "lichen 0..100 of own strains (+), opponent's (-) (owner by "
       "team.factory_strains)",
       "/100"},
      {Plane::kTeamWaterTotal, "team_water",
       "own minus opponent factory water, broadcast", "/1000"},
      {Plane::kTeamMetalTotal, "team_metal",
       "own minus opponent factory metal, broadcast", "/1000"},
      {Plane::kTeamUnitCount, "team_units",
       "own minus opponent robot count, broadcast", "/50"},
      {Plane::kQueueHeadType, "queue_head_type",
       "robot's queue front type + 1 (1..6; 0 when empty), signed by owner",
       "/6"},
      {Plane::kQueueHeadDirection, "queue_head_direction",
       "robot's queue front direction (0..4), signed by owner", "/4"},
      {Plane::kOwnFactoryCount, "own_factories", "own factory count, broadcast",
       "/5"},
      {Plane::kOpponentFactoryCount, "opponent_factories",
       "minus the opponent's factory count, broadcast", "/5"},
  };
  return *table;
}

std::vector<std::string> DefaultFeatureNames() {
  std::vector<std::string> names;
  for (const PlaneInfo& p : PlaneTable()) {
    if (p.plane <= Plane::kFactoryMetal) names.emplace_back(p.name);
  }
  return names;
}

std::vector<std::string> PublishedFeatureNames() {
  std::vector<std::string> names;
  for (const PlaneInfo& p : PlaneTable()) {
    if (p.plane <= Plane::kFactoryWillSurvive) names.emplace_back(p.name);
  }
  return names;
}

std::vector<std::string> PaperPlusGlobalFeatureNames() {
  std::vector<std::string> names = DefaultFeatureNames();
  for (Plane plane : {Plane::kTurnProgress, Plane::kOwnFactoryCount,
                      Plane::kOpponentFactoryCount}) {
    names.emplace_back(PlaneTable()[static_cast<size_t>(plane)].name);
  }
  return names;
}

absl::StatusOr<Spec> Spec::Create(int map_size,
                                  const std::vector<std::string>& feature_names,
                                  const ActionSpaceOptions& actions) {
  if (map_size < 5 || map_size > 1024) {
    return absl::InvalidArgumentError(
        absl::StrCat("map size ", map_size, " is not in 5..1024"));
  }
  if (feature_names.empty())
    return absl::InvalidArgumentError("the feature list is empty");
  std::vector<Plane> planes;
  for (const std::string& name : feature_names) {
    const auto& table = PlaneTable();
    auto it = std::find_if(table.begin(), table.end(),
                           [&](const PlaneInfo& p) { return p.name == name; });
    if (it == table.end()) {
      std::string known;
      for (const PlaneInfo& p : table)
        absl::StrAppend(&known, known.empty() ? "" : ", ", std::string(p.name));
      return absl::InvalidArgumentError(absl::StrCat(
          "unknown feature plane '", name, "'; known planes: ", known));
    }
    if (std::find(planes.begin(), planes.end(), it->plane) != planes.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat("feature plane '", name, "' listed twice"));
    }
    planes.push_back(it->plane);
  }
  return Spec(map_size, std::move(planes), actions);
}

int Spec::PlaneIndex(Plane plane) const {
  for (int i = 0; i < num_planes(); ++i) {
    if (planes_[i] == plane) return i;
  }
  return -1;
}

}  // namespace luxrl::rl
