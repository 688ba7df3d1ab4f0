// Per-cell action decoding and invalid-action masks (paper-design section 3).
//
// Decoding: a robot choice becomes a one-action queue
// [type, dir, res, amount, repeat = 0, n = 1]:
//
//   choice          Lux action vector
//   NOOP            none (the robot keeps its queue; no queue cost)
//   move d          [0, d + 1, 0, 0, 0, 1]    d: 0..3 = up, right, down, left
//   transfer        [1, dir, res, amount, 0, 1]
//                   dir: 0..4 = centre, up, right, down, left;
//                   res: ice 0, ore 1, power 4;
//                   amount = floor(frac * held), frac = 25/50/75/95 %
//                   (95 -> 100 % for ice and ore with
//                   ActionSpaceOptions.whole_cargo_transfers),
//                   held = cargo.ice / cargo.ore / power at decode time
//                   (before the queue cost), computed in integers
//                   (held * pct / 100, the exact floor), clamped to
//                   [0, max_transfer_amount]
//   pickup          [2, 0, 4, battery_capacity - power, 0, 1]  (power only)
//   dig             [3, 0, 0, 0, 0, 1]
//   self-destruct   [4, 0, 0, 0, 0, 1]
//   factory         build light -> 0, build heavy -> 1, water -> 2,
//                   NOOP -> no entry
// Out-of-range component values decode as NOOP (never an out-of-space action).
// EncodeActions goes the other way (engine actions, e.g. a scripted agent's,
// to the nearest choices); it inverts DecodeActions where the table is
// one-to-one (actions.h lists what it loses).
// With skip_unchanged_queue, a robot whose queue front already equals the
// decoded action gets no entry (it runs that front; no queue cost).
//
// Masks (bit set = allowed). qc = ACTION_QUEUE_POWER_COST of the robot's type,
// p = its power, t(d) = the tile next to it in direction d. Cells without an
// own robot / own factory centre have no bit set.
//
//   bit                 allowed iff
//   type NOOP           always (on a robot cell)
//   every other type    p > qc, and its own rule below
//   type move           some move direction is allowed
//   move dir d          t(d) is on the map and not an opponent factory tile,
//                       and p > move_cost(d) + qc, where move_cost(d) =
//                       floor(MOVE_COST + RUBBLE_MOVEMENT_COST * rubble[t(d)])
//                       (the engine's formula and start-of-turn rubble)
//   type transfer       some transfer direction and some resource is allowed
//   transfer centre     the robot stands on an own factory tile
//   transfer dir d      t(d) is on the map and is an own factory tile or holds
//                       a unit (of either team)
//   resource ice / ore  cargo.ice > 0 / cargo.ore > 0
//   resource power      p >= 5
//   amount (all 4)      always (on a robot cell)
//   type pickup         the robot stands on an own factory tile
//   type dig            the tile is no factory tile, has rubble, lichen, ice
//                       or ore, and p - qc > DIG_COST
//   type self-destruct  p - qc > SELF_DESTRUCT_COST
//   factory NOOP        always (on an own factory centre)
//   build light/heavy   metal >= METAL_COST and power >= POWER_COST of the
//                       robot type
//   water               water - 1 > ceil(owned / F) and
//                       ceil(|grow_lichen_positions| / F) <= water, where
//                       F = LICHEN_WATERING_COST_FACTOR, owned = tiles whose
//                       lichen strain is this factory's id, and
//                       grow_lichen_positions = the factory's cached grow set
//                       (the one the engine validates with)
//
// With MaskOptions.forbid_pointless (default) these rules change:
//
//   transfer dir d      t(d) is an own factory tile or holds an own unit
//                       (never an opponent's robot: that gives it the cargo)
//   resource r          held(r) * top / 100 >= 1, top = the largest bucket's
//                       percent (some amount moves anything; so with 95 %
//                       ice / ore need >= 2, and power keeps p >= 5)
//   amount k            held(r) * pct(k) / 100 >= 1 for every allowed
//                       resource r (components are drawn independently, so
//                       an amount is allowed only if it moves something
//                       whichever allowed resource is drawn); the largest
//                       bucket's bit is always allowed
//   type pickup         also needs p < battery capacity
//
// Relation to the engine (lux-s2-rules.md 2.4, 3.2): an allowed robot action
// passes the queue-update power check (p >= qc) and the engine's validation,
// so an allowed one-action queue is executed this turn (the robot may still
// die in a collision); allowed builds always run. One exception: watering is
// validated with the cached grow set but executed with the set recomputed
// after this turn's digs, moves and unit deaths (step 11); if that set costs
// more than the factory's water, the watering is skipped although it
// validated (rare; the second water condition makes validation certain).
// The "<=" power rules are one unit stricter than the engine's "<"
// (p == qc, p - qc == cost): such actions would run but leave the robot with
// no power; the paper forbids them. A component has no allowed bit only when
// every type that uses it is forbidden (no move direction => no move; no
// transfer direction or resource => no transfer); the learner must treat such
// a component as unused (e.g. masked logits large negative, not -inf).
#include "common/rl/actions.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include "common/util/check.h"

namespace luxrl::rl {
namespace {

// Lux resource index of each transfer-resource choice: ice, ore, power.
constexpr int kLuxTransferResource[kTransferResources] = {0, 1, 4};
constexpr int kMinPowerTransfer = 5;

constexpr uint32_t Bit(RobotComponent c, int i) {
  return 1u << (kRobotComponentOffset[static_cast<int>(c)] + i);
}
constexpr uint32_t ComponentBits(RobotComponent c) {
  return ((1u << kRobotComponentSize[static_cast<int>(c)]) - 1u)
         << kRobotComponentOffset[static_cast<int>(c)];
}

int64_t ClampAmount(int64_t amount, const lux::EnvConfig& config) {
  return std::clamp<int64_t>(amount, 0, config.max_transfer_amount);
}

uint32_t RobotMask(const Spec& spec, const lux::Game& game, int player,
                   const lux::Unit& u, const MaskOptions& options) {
  const lux::State& s = game.state();
  const lux::Board& b = s.board;
  const lux::UnitConfig& uc = s.config.Robot(u.type);
  const int qc = uc.action_queue_power_cost;
  const int p = u.power;
  const int tile = b.Index(u.pos);
  const int32_t occ = b.factory_occupancy[tile];
  const bool on_own_factory =
      occ != -1 && game.FindFactory(player, occ) != nullptr;

  uint32_t move_bits = 0;
  uint32_t tdir_bits =
      on_own_factory ? Bit(RobotComponent::kTransferDirection, 0) : 0u;
  for (int d = 1; d < lux::kNumDirections; ++d) {
    const int tx = u.pos.x + lux::kDeltaX[d];
    const int ty = u.pos.y + lux::kDeltaY[d];
    if (!b.OnMap(tx, ty)) continue;
    const int t = b.Index(tx, ty);
    const int32_t tocc = b.factory_occupancy[t];
    const bool own_factory =
        tocc != -1 && game.FindFactory(player, tocc) != nullptr;
    const lux::Unit* other = game.UnitAt(tx, ty);
    const bool receiver =
        own_factory ||
        (other != nullptr && (!options.forbid_pointless ||
                              game.FindUnit(player, other->id) != nullptr));
    if (receiver) tdir_bits |= Bit(RobotComponent::kTransferDirection, d);
    if (tocc != -1 && !own_factory) continue;  // opponent factory tile
    const int cost = static_cast<int>(
        std::floor(uc.move_cost + uc.rubble_movement_cost * b.rubble[t]));
    if (p > cost + qc) move_bits |= Bit(RobotComponent::kMoveDirection, d - 1);
  }
  uint32_t res_bits = 0;
  uint32_t amount_bits = ComponentBits(RobotComponent::kAmount);
  const int64_t held[kTransferResources] = {u.cargo.ice, u.cargo.ore, p};
  for (int r = 0; r < kTransferResources; ++r) {
    const int64_t minimum = r == 2 ? kMinPowerTransfer : 1;
    if (held[r] < minimum) continue;
    if (options.forbid_pointless) {
      if (held[r] * spec.TransferPercent(r, kTransferAmounts - 1) / 100 < 1) {
        continue;
      }
      for (int k = 0; k < kTransferAmounts; ++k) {
        if (held[r] * spec.TransferPercent(r, k) / 100 < 1) {
          amount_bits &= ~Bit(RobotComponent::kAmount, k);
        }
      }
    }
    res_bits |= Bit(RobotComponent::kResource, r);
  }

  uint32_t m = Bit(RobotComponent::kType, kRobotNoop) | amount_bits |
               move_bits | tdir_bits | res_bits;
  if (p > qc) {
    if (move_bits != 0) m |= Bit(RobotComponent::kType, kRobotMove);
    if (tdir_bits != 0 && res_bits != 0) {
      m |= Bit(RobotComponent::kType, kRobotTransfer);
    }
    if (on_own_factory &&
        (!options.forbid_pointless || p < uc.battery_capacity)) {
      m |= Bit(RobotComponent::kType, kRobotPickup);
    }
    const bool diggable = b.rubble[tile] > 0 || b.lichen[tile] > 0 ||
                          b.ice[tile] > 0 || b.ore[tile] > 0;
    if (occ == -1 && diggable && p - qc > uc.dig_cost) {
      m |= Bit(RobotComponent::kType, kRobotDig);
    }
    if (p - qc > uc.self_destruct_cost) {
      m |= Bit(RobotComponent::kType, kRobotSelfDestruct);
    }
  }
  return m;
}

int CeilDiv(int a, int b) { return (a + b - 1) / b; }

// What a transfer choice of resource `r` and amount bucket `k` moves for
// `unit` (the decoding table's amount).
int64_t TransferAmount(const Spec& spec, const lux::Unit& unit, int r, int k,
                       const lux::EnvConfig& config) {
  const int res = kLuxTransferResource[r];
  const int64_t held = res == 0   ? unit.cargo.ice
                       : res == 1 ? unit.cargo.ore
                                  : unit.power;
  return ClampAmount(held * spec.TransferPercent(r, k) / 100, config);
}

}  // namespace

bool RobotChoiceAllowed(const RobotChoice& c, uint32_t mask) {
  if (c.type < 0 || c.type >= kRobotActionTypes ||
      (mask & Bit(RobotComponent::kType, c.type)) == 0) {
    return false;
  }
  if (c.type == kRobotMove) {
    return (mask & Bit(RobotComponent::kMoveDirection, c.move_direction)) != 0;
  }
  if (c.type == kRobotTransfer) {
    return (mask & Bit(RobotComponent::kTransferDirection,
                       c.transfer_direction)) != 0 &&
           (mask & Bit(RobotComponent::kAmount, c.amount)) != 0 &&
           (mask & Bit(RobotComponent::kResource, c.resource)) != 0;
  }
  return true;
}

void ComputeMasks(const Spec& spec, const lux::Game& game, int player,
                  ActionMasks& masks, const MaskOptions& options) {
  const lux::State& s = game.state();
  const lux::Board& b = s.board;
  LUXRL_CHECK(spec.map_size() == b.size);
  LUXRL_CHECK(player >= 0 && player < lux::kNumPlayers);
  const int n = spec.num_cells();
  masks.robot.assign(n, 0u);
  masks.factory.assign(n, 0u);

  for (const lux::Unit& u : s.units[player]) {
    masks.robot[spec.Cell(u.pos.x, u.pos.y)] =
        RobotMask(spec, game, player, u, options);
  }

  const auto& factories = s.factories[player];
  const int factor = s.config.lichen_watering_cost_factor;
  const lux::UnitConfig& light = s.config.Robot(lux::UnitType::kLight);
  const lux::UnitConfig& heavy = s.config.Robot(lux::UnitType::kHeavy);
  // Owned lichen tiles are counted (one board scan) only when some factory's
  // water decision depends on the count: water - 1 > ceil(owned / F) always
  // holds when water - 1 > ceil(num_cells / F) and never when water <= 1.
  const int always_enough = CeilDiv(b.NumCells(), factor);
  bool need_count = false;
  for (const lux::Factory& f : factories) {
    if (f.cargo.water > 1 && f.cargo.water - 1 <= always_enough) {
      need_count = true;
    }
  }
  // Owned tiles by factory index, for the first kCounted factories (the
  // rules allow at most 5; any more take a slow path).
  constexpr int kCounted = 8;
  int owned[kCounted] = {0};
  if (need_count) {
    const int nf = static_cast<int>(factories.size());
    const int32_t* strains = b.lichen_strains.data();
    for (int t = 0, nc = b.NumCells(); t < nc; ++t) {
      const int32_t st = strains[t];
      if (st < 0) continue;
      for (int i = 0; i < nf && i < kCounted; ++i) {
        if (factories[i].id == st) {
          ++owned[i];
          break;
        }
      }
    }
  }
  for (int i = 0; i < static_cast<int>(factories.size()); ++i) {
    const lux::Factory& f = factories[i];
    uint8_t m = 1u << kFactoryNoop;
    if (f.cargo.metal >= light.metal_cost && f.power >= light.power_cost) {
      m |= 1u << kFactoryBuildLight;
    }
    if (f.cargo.metal >= heavy.metal_cost && f.power >= heavy.power_cost) {
      m |= 1u << kFactoryBuildHeavy;
    }
    const int water = f.cargo.water;
    if (water > 1 && CeilDiv(static_cast<int>(f.grow_lichen_positions.size()),
                             factor) <= water) {
      int own = 0;
      if (water - 1 <= always_enough) {
        if (i < kCounted) {
          own = owned[i];
        } else {
          own = static_cast<int>(std::count(b.lichen_strains.begin(),
                                            b.lichen_strains.end(), f.id));
        }
      }
      if (water - 1 > CeilDiv(own, factor)) m |= 1u << kFactoryWater;
    }
    masks.factory[spec.Cell(f.pos.x, f.pos.y)] = m;
  }
}

std::optional<lux::UnitAction> DecodeRobotChoice(const Spec& spec,
                                                 const lux::Game& game,
                                                 const lux::Unit& unit,
                                                 const RobotChoice& choice) {
  const lux::EnvConfig& config = game.config();
  switch (choice.type) {
    case kRobotMove:
      if (choice.move_direction < 0 ||
          choice.move_direction >= kMoveDirections) {
        break;
      }
      return lux::MakeMove(choice.move_direction + 1);
    case kRobotTransfer: {
      if (choice.transfer_direction < 0 ||
          choice.transfer_direction >= kTransferDirections ||
          choice.amount < 0 || choice.amount >= kTransferAmounts ||
          choice.resource < 0 || choice.resource >= kTransferResources) {
        break;
      }
      return lux::MakeTransfer(
          choice.transfer_direction, kLuxTransferResource[choice.resource],
          TransferAmount(spec, unit, choice.resource, choice.amount, config));
    }
    case kRobotPickup: {
      const int64_t amount =
          config.Robot(unit.type).battery_capacity - unit.power;
      return lux::MakePickup(4, ClampAmount(amount, config));
    }
    case kRobotDig:
      return lux::MakeDig();
    case kRobotSelfDestruct:
      return lux::MakeSelfDestruct();
    default:
      break;
  }
  return std::nullopt;
}

lux::PlayerAction DecodeActions(const Spec& spec, const lux::Game& game,
                                int player, const RobotChoice* robot,
                                const int8_t* factory,
                                const DecodeOptions& options) {
  const lux::State& s = game.state();
  LUXRL_CHECK(spec.map_size() == s.board.size);
  lux::PlayerAction out;
  out.main.kind = lux::MainAction::Kind::kObject;
  auto& entries = out.main.entries;
  entries.reserve(s.units[player].size() + s.factories[player].size());
  for (const lux::Unit& u : s.units[player]) {
    const std::optional<lux::UnitAction> a =
        DecodeRobotChoice(spec, game, u, robot[spec.Cell(u.pos.x, u.pos.y)]);
    if (!a.has_value()) continue;
    if (options.skip_unchanged_queue && !u.action_queue.empty() &&
        u.action_queue.front() == *a) {
      continue;
    }
    entries.push_back(lux::MakeQueueEntry(u.id, {*a}));
  }
  for (const lux::Factory& f : s.factories[player]) {
    switch (factory[spec.Cell(f.pos.x, f.pos.y)]) {
      case kFactoryBuildLight:
        entries.push_back(
            lux::MakeFactoryEntry(f.id, lux::FactoryAction::kBuildLight));
        break;
      case kFactoryBuildHeavy:
        entries.push_back(
            lux::MakeFactoryEntry(f.id, lux::FactoryAction::kBuildHeavy));
        break;
      case kFactoryWater:
        entries.push_back(
            lux::MakeFactoryEntry(f.id, lux::FactoryAction::kWater));
        break;
      default:
        break;
    }
  }
  return out;
}

RobotChoice EncodeRobotAction(const Spec& spec, const lux::Game& game,
                              const lux::Unit& unit,
                              const lux::UnitAction& action) {
  RobotChoice c;  // NOOP, unused components 0
  switch (action.type) {
    case static_cast<int64_t>(lux::ActionType::kMove):
      if (action.direction >= 1 && action.direction < lux::kNumDirections) {
        c.type = kRobotMove;
        c.move_direction = static_cast<int8_t>(action.direction - 1);
      }
      break;
    case static_cast<int64_t>(lux::ActionType::kTransfer): {
      if (action.direction < 0 || action.direction >= kTransferDirections) {
        break;
      }
      int r = -1;
      for (int i = 0; i < kTransferResources; ++i) {
        if (kLuxTransferResource[i] == action.resource) r = i;
      }
      if (r < 0) break;  // water / metal: robots never carry them
      c.type = kRobotTransfer;
      c.transfer_direction = static_cast<int8_t>(action.direction);
      c.resource = static_cast<int8_t>(r);
      // The smallest bucket that moves at least what was asked: a scripted
      // "all of it" becomes the largest (95 %, or 100 % with
      // whole_cargo_transfers); the engine moves no more than is held.
      c.amount = kTransferAmounts - 1;
      for (int k = 0; k < kTransferAmounts; ++k) {
        if (TransferAmount(spec, unit, r, k, game.config()) >= action.amount) {
          c.amount = static_cast<int8_t>(k);
          break;
        }
      }
      break;
    }
    case static_cast<int64_t>(lux::ActionType::kPickup):
      if (action.resource == 4) c.type = kRobotPickup;
      break;
    case static_cast<int64_t>(lux::ActionType::kDig):
      c.type = kRobotDig;
      break;
    case static_cast<int64_t>(lux::ActionType::kSelfDestruct):
      c.type = kRobotSelfDestruct;
      break;
    default:  // recharge (waiting), or outside the action space
      break;
  }
  return c;
}

void EncodeActions(const Spec& spec, const lux::Game& game, int player,
                   const lux::PlayerAction& action, RobotChoice* robot,
                   int8_t* factory) {
  const lux::State& s = game.state();
  LUXRL_CHECK(spec.map_size() == s.board.size);
  LUXRL_CHECK(player >= 0 && player < lux::kNumPlayers);
  std::fill(robot, robot + spec.num_cells(), RobotChoice{});
  std::fill(factory, factory + spec.num_cells(), int8_t{kFactoryNoop});
  // Without an entry a robot runs its current queue's front.
  for (const lux::Unit& u : s.units[player]) {
    if (u.action_queue.empty()) continue;
    robot[spec.Cell(u.pos.x, u.pos.y)] =
        EncodeRobotAction(spec, game, u, u.action_queue.front());
  }
  if (action.main.kind != lux::MainAction::Kind::kObject) return;
  for (const lux::ActionEntry& e : action.main.entries) {
    if (e.target == lux::ActionEntry::Target::kUnit) {
      if (!e.unit_value_is_list || e.unit_format_raises) continue;
      const lux::Unit* u = game.FindUnit(player, e.id);
      if (u == nullptr) continue;
      robot[spec.Cell(u->pos.x, u->pos.y)] =
          e.queue.empty() ? RobotChoice{}
                          : EncodeRobotAction(spec, game, *u, e.queue.front());
    } else if (e.target == lux::ActionEntry::Target::kFactory) {
      const lux::Factory* f = game.FindFactory(player, e.id);
      if (f == nullptr) continue;
      int8_t choice = kFactoryNoop;
      switch (e.factory_action) {
        case static_cast<int8_t>(lux::FactoryAction::kBuildLight):
          choice = kFactoryBuildLight;
          break;
        case static_cast<int8_t>(lux::FactoryAction::kBuildHeavy):
          choice = kFactoryBuildHeavy;
          break;
        case static_cast<int8_t>(lux::FactoryAction::kWater):
          choice = kFactoryWater;
          break;
        default:
          break;
      }
      factory[spec.Cell(f->pos.x, f->pos.y)] = choice;
    }
  }
}

const char* EncodingLossName(EncodingLoss loss) {
  switch (loss) {
    case EncodingLoss::kNone:
      return "none";
    case EncodingLoss::kQueueCancel:
      return "queue_cancel";
    case EncodingLoss::kRecharge:
      return "recharge";
    case EncodingLoss::kMoveCentre:
      return "move_centre";
    case EncodingLoss::kTransferAmount:
      return "transfer_amount";
    case EncodingLoss::kTransferResource:
      return "transfer_resource";
    case EncodingLoss::kPickup:
      return "pickup";
    case EncodingLoss::kOther:
      break;
  }
  return "other";
}

namespace {

// What a robot does this turn with one-action semantics: n and repeat only
// matter for later turns.
bool SameThisTurn(const std::optional<lux::UnitAction>& a,
                  const std::optional<lux::UnitAction>& b) {
  if (a.has_value() != b.has_value()) return false;
  if (!a.has_value()) return true;
  return a->type == b->type && a->direction == b->direction &&
         a->resource == b->resource && a->amount == b->amount;
}

EncodingLoss ClassifyLoss(const std::optional<lux::UnitAction>& wanted) {
  if (!wanted.has_value()) return EncodingLoss::kQueueCancel;
  switch (wanted->action_type()) {
    case lux::ActionType::kRecharge:
      return EncodingLoss::kRecharge;
    case lux::ActionType::kMove:
      return wanted->direction == 0 ? EncodingLoss::kMoveCentre
                                    : EncodingLoss::kOther;
    case lux::ActionType::kTransfer:
      return wanted->resource == 2 || wanted->resource == 3
                 ? EncodingLoss::kTransferResource
                 : EncodingLoss::kTransferAmount;
    case lux::ActionType::kPickup:
      return EncodingLoss::kPickup;
    default:
      return EncodingLoss::kOther;
  }
}

}  // namespace

void CheckEncoding(const Spec& spec, const lux::Game& game, int player,
                   const lux::PlayerAction& action, const RobotChoice* robot,
                   EncodingLoss* loss) {
  const lux::State& s = game.state();
  LUXRL_CHECK(spec.map_size() == s.board.size);
  LUXRL_CHECK(player >= 0 && player < lux::kNumPlayers);
  std::fill(loss, loss + spec.num_cells(), EncodingLoss::kNone);
  const std::vector<lux::Unit>& units = s.units[player];
  auto front = [](const lux::Unit& u) -> std::optional<lux::UnitAction> {
    if (u.action_queue.empty()) return std::nullopt;
    return u.action_queue.front();
  };
  std::vector<std::optional<lux::UnitAction>> wanted(units.size());
  for (size_t i = 0; i < units.size(); ++i) wanted[i] = front(units[i]);
  if (action.main.kind == lux::MainAction::Kind::kObject) {
    // As EncodeActions reads them: the last entry of a unit counts.
    for (const lux::ActionEntry& e : action.main.entries) {
      if (e.target != lux::ActionEntry::Target::kUnit ||
          !e.unit_value_is_list || e.unit_format_raises) {
        continue;
      }
      const lux::Unit* u = game.FindUnit(player, e.id);
      if (u == nullptr) continue;
      const size_t i = static_cast<size_t>(u - units.data());
      if (e.queue.empty()) {
        wanted[i] = std::nullopt;
      } else {
        wanted[i] = e.queue.front();
      }
    }
  }
  for (size_t i = 0; i < units.size(); ++i) {
    const lux::Unit& u = units[i];
    const int cell = spec.Cell(u.pos.x, u.pos.y);
    std::optional<lux::UnitAction> done =
        DecodeRobotChoice(spec, game, u, robot[cell]);
    if (!done.has_value()) done = front(u);
    if (!SameThisTurn(done, wanted[i])) loss[cell] = ClassifyLoss(wanted[i]);
  }
}

}  // namespace luxrl::rl
