#include "common/lux/action.h"

#include <utility>

namespace luxrl::lux {

UnitAction FormatUnitAction(const std::array<int64_t, 6>& v) {
  UnitAction a;
  a.type = v[0];
  a.repeat = v[4];
  a.n = v[5];
  switch (static_cast<ActionType>(v[0])) {
    case ActionType::kMove:
      a.direction = v[1];
      break;
    case ActionType::kTransfer:
      a.direction = v[1];
      a.resource = v[2];
      a.amount = v[3];
      break;
    case ActionType::kPickup:
      a.resource = v[2];
      a.amount = v[3];
      break;
    case ActionType::kRecharge:
      a.amount = v[3];
      break;
    case ActionType::kDig:
    case ActionType::kSelfDestruct:
      break;
  }
  return a;
}

bool UnitVectorInSpace(const std::array<int64_t, 6>& v,
                       int max_transfer_amount) {
  return v[0] >= 0 && v[0] < kNumActionTypes && v[1] >= 0 &&
         v[1] < kNumDirections && v[2] >= 0 && v[2] < kNumResources &&
         v[3] >= 0 && v[3] <= static_cast<int64_t>(max_transfer_amount) + 1 &&
         v[4] >= 0 && v[4] <= 9999 && v[5] >= 1 && v[5] <= 9999;
}

ActionEntry MakeQueueEntry(int32_t unit_id, std::vector<UnitAction> queue) {
  ActionEntry e;
  e.target = ActionEntry::Target::kUnit;
  e.id = unit_id;
  e.queue = std::move(queue);
  return e;
}

ActionEntry MakeFactoryEntry(int32_t factory_id, FactoryAction action) {
  ActionEntry e;
  e.target = ActionEntry::Target::kFactory;
  e.id = factory_id;
  e.factory_action = static_cast<int8_t>(action);
  return e;
}

UnitAction MakeMove(int direction, int64_t repeat, int64_t n) {
  return FormatUnitAction({0, direction, 0, 0, repeat, n});
}
UnitAction MakeTransfer(int direction, int resource, int64_t amount,
                        int64_t repeat, int64_t n) {
  return FormatUnitAction({1, direction, resource, amount, repeat, n});
}
UnitAction MakePickup(int resource, int64_t amount, int64_t repeat, int64_t n) {
  return FormatUnitAction({2, 0, resource, amount, repeat, n});
}
UnitAction MakeDig(int64_t repeat, int64_t n) {
  return FormatUnitAction({3, 0, 0, 0, repeat, n});
}
UnitAction MakeSelfDestruct(int64_t repeat, int64_t n) {
  return FormatUnitAction({4, 0, 0, 0, repeat, n});
}
UnitAction MakeRecharge(int64_t target_power, int64_t repeat, int64_t n) {
  return FormatUnitAction({5, 0, 0, target_power, repeat, n});
}

PlayerAction MakeBid(int faction, int64_t bid) {
  PlayerAction a;
  a.bid.kind = BidAction::Kind::kValid;
  a.bid.faction = faction;
  a.bid.bid = JsonNumber::Int(bid);
  return a;
}

PlayerAction MakePlacement(int x, int y, int64_t water, int64_t metal) {
  PlayerAction a;
  a.placement.kind = PlacementAction::Kind::kPlace;
  a.placement.spawn_x = x;
  a.placement.spawn_y = y;
  a.placement.water = JsonNumber::Int(water);
  a.placement.metal = JsonNumber::Int(metal);
  return a;
}

}  // namespace luxrl::lux
