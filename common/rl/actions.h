// The per-cell action space of the pixel-to-pixel policy (paper-design section
// 3): choices per cell, their decoding into Lux actions, and the invalid-action
// masks. Only cells holding an own robot (robot actions) or an own factory
// centre (factory actions) are used. Pure functions; thread-safe.
#ifndef LUXRL_COMMON_RL_ACTIONS_H_
#define LUXRL_COMMON_RL_ACTIONS_H_

#include <cstdint>
#include <optional>
#include <vector>

#include "common/lux/action.h"
#include "common/lux/game.h"
#include "common/rl/spec.h"

namespace luxrl::rl {

// One cell's robot choice: one index per component (components the type does
// not use are ignored).
struct RobotChoice {
  int8_t type = kRobotNoop;
  int8_t move_direction = 0;
  int8_t transfer_direction = 0;
  int8_t amount = 0;
  int8_t resource = 0;
  bool operator==(const RobotChoice& o) const {
    return type == o.type && move_direction == o.move_direction &&
           transfer_direction == o.transfer_direction && amount == o.amount &&
           resource == o.resource;
  }
};

// Per-cell masks: bit i of robot[cell] allows logit i of the 22 (component
// offsets in spec.h); bit i of factory[cell] allows factory action i. Cells
// without an own robot / factory centre have all bits clear.
struct ActionMasks {
  std::vector<uint32_t> robot;   // num_cells
  std::vector<uint8_t> factory;  // num_cells
};

struct DecodeOptions {
  // Do not re-send (and re-pay for) a queue whose front already equals the
  // decoded action.
  bool skip_unchanged_queue = true;
};

struct MaskOptions {
  // Beyond the paper, also forbid actions that are legal but can only hurt
  // or do nothing: a transfer onto an opponent's robot (it gives the
  // opponent the cargo), a transfer amount that decodes to 0 for an allowed
  // resource, a resource of which no amount decodes above 0, and a pickup
  // with a full battery (see actions.cc).
  bool forbid_pointless = true;
};

// The masks of paper-design section 3 for `player` (resized to
// spec.num_cells()), with the extra rules of `options`.
void ComputeMasks(const Spec& spec, const lux::Game& game, int player,
                  ActionMasks& masks, const MaskOptions& options = {});

// Whether `mask` (a robot cell's bits from ComputeMasks) allows every
// component that `choice`'s type uses (the components log-probabilities
// count, nn/distributions.h).
bool RobotChoiceAllowed(const RobotChoice& choice, uint32_t mask);

// Decodes per-cell choices (arrays of spec.num_cells(), indexed y * W + x) into
// the player's main-phase action: one single-action queue per acting robot, one
// action per acting factory.
lux::PlayerAction DecodeActions(const Spec& spec, const lux::Game& game,
                                int player, const RobotChoice* robot,
                                const int8_t* factory,
                                const DecodeOptions& options = {});

// The Lux action a robot choice decodes to for `unit` (nullopt for NOOP).
// Exposed for tests.
std::optional<lux::UnitAction> DecodeRobotChoice(const Spec& spec,
                                                 const lux::Game& game,
                                                 const lux::Unit& unit,
                                                 const RobotChoice& choice);

// Encodes `player`'s main-phase engine action (as a scripted agent makes it:
// unit queues, factory actions) as the per-cell choices (arrays of
// spec.num_cells(), indexed y * W + x, every cell written) closest to what it
// makes each own robot and factory do this turn. A robot's action this turn
// is the first of its new queue when `action` has an entry for it (an empty
// queue: NOOP), else the front of its current queue (none: NOOP); it maps to
// a choice as EncodeRobotAction says. A factory's entry gives its choice (no
// entry: NOOP); cells without an own robot / factory centre get NOOP. For
// several entries of one actor the last counts; entries of other players'
// or unknown actors, and malformed ones, are ignored.
//
// Lossy: only the first action of a queue is kept (DecodeActions sends it as
// a one-action queue: n, repeat and the rest are dropped, so a multi-turn
// queue is re-sent, and its queue cost paid, every turn it stays the plan);
// an empty queue (cancel) becomes NOOP, which keeps the current queue;
// transfer amounts snap to a 25/50/75/95 % bucket (never all of the cargo:
// the last unit of ice or ore cannot be handed over, unless the spec's
// whole_cargo_transfers makes the largest bucket 100 %); pickups other than
// power, transfers of water or metal, recharge and move-centre become NOOP;
// a power pickup fills the battery (as much as the factory has) whatever
// amount was asked for; the queue-update power check is not modelled.
void EncodeActions(const Spec& spec, const lux::Game& game, int player,
                   const lux::PlayerAction& action, RobotChoice* robot,
                   int8_t* factory);

// The choice nearest to `action` run by `unit` this turn (NOOP where the
// action space has none): move d -> move d - 1 (centre: NOOP); transfer of
// ice / ore / power -> transfer in its direction, with the smallest amount
// bucket whose decoded amount (DecodeRobotChoice, from the unit's cargo now)
// is at least the requested amount, else the largest; water / metal: NOOP;
// pickup of power -> pickup, others NOOP; dig; self-destruct; recharge and
// anything else -> NOOP. Components the type does not use are 0.
RobotChoice EncodeRobotAction(const Spec& spec, const lux::Game& game,
                              const lux::Unit& unit,
                              const lux::UnitAction& action);

// Why a robot's choice from EncodeActions does not make it do what the
// engine action would (the encoding is lossy, see EncodeActions).
enum class EncodingLoss : uint8_t {
  kNone = 0,          // reproduced (or no own robot on the cell)
  kQueueCancel,       // the action stops the robot; a NOOP keeps its queue
  kRecharge,          // recharge has no choice
  kMoveCentre,        // a move to the centre has no choice
  kTransferAmount,    // an amount no bucket decodes to (e.g. the last unit)
  kTransferResource,  // water or metal
  kPickup,            // a pickup other than filling the battery with power
  kOther,             // anything else (a malformed or out-of-space action)
};
inline constexpr int kNumEncodingLosses = 8;
const char* EncodingLossName(EncodingLoss loss);

// For `player`'s robots: whether the choices `robot` (EncodeActions of
// `action`) make each do this turn exactly what `action` makes it do:
// the same type, direction, resource and amount (n and repeat aside, since
// choices decode to one-action queues). `action` makes a robot run its new
// queue's first action when it has an entry (an empty queue: nothing), else
// its current queue's front (none: nothing); a choice makes it run what
// DecodeRobotChoice gives, or for NOOP its current queue's front. Writes
// spec.num_cells() values to `loss`: kNone where reproduced and on cells
// without an own robot, else why not.
void CheckEncoding(const Spec& spec, const lux::Game& game, int player,
                   const lux::PlayerAction& action, const RobotChoice* robot,
                   EncodingLoss* loss);

}  // namespace luxrl::rl

#endif  // LUXRL_COMMON_RL_ACTIONS_H_
