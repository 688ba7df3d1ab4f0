#include "common/trajectory/segment.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "common/lux/game_codec.h"
#include "common/util/check.h"
#include "common/util/strings.h"

namespace luxrl::trajectory {
namespace {

absl::Status Refuse(RejectReason why, RejectReason* reason,
                    std::string message) {
  if (reason != nullptr) *reason = why;
  return absl::InvalidArgumentError(
      absl::StrCat("segment refused (", util::Sv(RejectReasonName(why)), "): ",
                   message));
}

}  // namespace

int LearnerSideCount(uint32_t learner_sides) {
  switch (learner_sides) {
    case 1:
    case 2:
      return 1;
    case 3:
      return 2;
    default:
      return 0;
  }
}

std::string_view RejectReasonName(RejectReason reason) {
  switch (reason) {
    case RejectReason::kNone:
      return "none";
    case RejectReason::kProtocolVersion:
      return "protocol_version";
    case RejectReason::kRunId:
      return "run_id";
    case RejectReason::kFingerprint:
      return "fingerprint";
    case RejectReason::kMalformed:
      return "malformed";
    case RejectReason::kBadState:
      return "bad_state";
    case RejectReason::kEndHash:
      return "end_hash";
  }
  return "unknown";
}

SegmentRecorder::SegmentRecorder(const rl::Spec& spec,
                                 const SegmentHeader& header,
                                 const lux::Game& game)
    : spec_(&spec) {
  LUXRL_CHECK(LearnerSideCount(header.learner_sides) > 0);
  segment_.set_protocol_version(kTrajectoryProtocolVersion);
  segment_.set_run_id(header.run_id);
  segment_.set_learner_start(header.learner_start);
  segment_.set_actor_id(header.actor_id);
  segment_.set_sequence(header.sequence);
  segment_.set_game_id(header.game_id);
  segment_.set_map_seed(header.map_seed);
  segment_.set_segment_index(header.segment_index);
  segment_.set_learner_sides(header.learner_sides);
  segment_.set_opponent_id(header.opponent_id);
  segment_.set_policy_version(header.policy_version);
  segment_.set_model_fingerprint(header.model_fingerprint);
  segment_.set_start_state(lux::EncodeGame(game));
}

void SegmentRecorder::AddStep(
    const lux::Game& game, const std::array<const rl::RobotChoice*, 2>& robot,
    const std::array<const int8_t*, 2>& factory, bool sparse,
    const std::vector<float>& log_probs, const std::vector<float>& values) {
  const int sides = LearnerSideCount(segment_.learner_sides());
  LUXRL_CHECK(static_cast<int>(log_probs.size()) == sides &&
              static_cast<int>(values.size()) == sides);
  LUXRL_CHECK(!(saw_sparse_ && !sparse));  // the curriculum never goes back
  for (int p = 0; p < 2; ++p) {
    choices_.Add(game, p, *spec_, robot[p], factory[p]);
  }
  for (int k = 0; k < sides; ++k) {
    segment_.add_log_prob(log_probs[k]);
    segment_.add_value(values[k]);
  }
  if (sparse) {
    saw_sparse_ = true;
  } else {
    ++dense_steps_;
  }
  ++steps_;
}

proto::Segment SegmentRecorder::Finish(const lux::Game& game,
                                       const proto::GameEnd* end) {
  segment_.set_num_steps(static_cast<uint32_t>(steps_));
  segment_.set_dense_steps(static_cast<uint32_t>(dense_steps_));
  segment_.set_choices(choices_.Finish());
  segment_.set_end_state_hash(lux::GameHash(game));
  if (end != nullptr) *segment_.mutable_end() = *end;
  return std::move(segment_);
}

absl::StatusOr<ReplayedSegment> ReplaySegment(
    const proto::Segment& segment, const rl::Spec& spec,
    const rl::GameStepOptions& options, const lux::EnvConfig& config,
    const ReplayExpectations& expect, RejectReason* reason) {
  if (reason != nullptr) *reason = RejectReason::kNone;
  if (segment.protocol_version() != kTrajectoryProtocolVersion) {
    return Refuse(RejectReason::kProtocolVersion, reason,
                  absl::StrCat("protocol version ", segment.protocol_version(),
                               ", this build speaks ",
                               kTrajectoryProtocolVersion));
  }
  if (segment.run_id() != expect.run_id) {
    return Refuse(RejectReason::kRunId, reason,
                  absl::StrCat("run id ", segment.run_id(), ", expected ",
                               expect.run_id));
  }
  if (segment.model_fingerprint() != expect.model_fingerprint) {
    return Refuse(RejectReason::kFingerprint, reason,
                  "made by a model of another shape or feature set");
  }
  const int sides = LearnerSideCount(segment.learner_sides());
  const int64_t num_steps = segment.num_steps();
  if (sides == 0) {
    return Refuse(RejectReason::kMalformed, reason,
                  absl::StrCat("learner_sides ", segment.learner_sides()));
  }
  if (num_steps < 1 || num_steps > expect.max_steps ||
      segment.dense_steps() > num_steps ||
      segment.log_prob_size() != num_steps * sides ||
      segment.value_size() != num_steps * sides) {
    return Refuse(RejectReason::kMalformed, reason,
                  absl::StrCat(num_steps, " steps, ", segment.dense_steps(),
                               " dense, ", segment.log_prob_size(),
                               " log-probs and ", segment.value_size(),
                               " values for ", sides, " side(s)"));
  }
  absl::StatusOr<lux::Game> start =
      lux::DecodeGame(segment.start_state(), config);
  if (!start.ok()) {
    return Refuse(RejectReason::kBadState, reason,
                  std::string(start.status().message()));
  }
  if (start->phase() != lux::Phase::kMain) {
    return Refuse(RejectReason::kBadState, reason,
                  "the snapshot is not of the main phase");
  }
  rl::GameStepper stepper(spec, options, *std::move(start));
  rl::ChoiceReader reader(segment.choices());
  const int cells = spec.num_cells();
  std::vector<rl::RobotChoice> robot(2 * static_cast<size_t>(cells));
  std::vector<int8_t> factory(2 * static_cast<size_t>(cells));
  rl::ActionMasks scratch;
  ReplayedSegment out;
  out.num_steps = static_cast<int>(num_steps);
  out.sides = sides;
  out.steps.reserve(static_cast<size_t>(num_steps * sides));
  for (int64_t t = 0; t < num_steps; ++t) {
    if (stepper.game().done()) {
      return Refuse(RejectReason::kMalformed, reason,
                    absl::StrCat("steps after the game ended (step ", t, ")"));
    }
    for (int p = 0; p < 2; ++p) {
      if (absl::Status read =
              reader.Read(stepper.game(), p, spec, &robot[p * cells],
                          &factory[p * cells]);
          !read.ok()) {
        return Refuse(RejectReason::kMalformed, reason,
                      absl::StrCat("step ", t, ": ", read.message()));
      }
    }
    const size_t first = out.steps.size();
    int k = 0;
    for (int p = 0; p < 2; ++p) {
      if ((segment.learner_sides() & (1u << p)) == 0) continue;
      ReplayedStep step;
      step.player = p;
      step.obs.resize(spec.obs_floats());
      step.robot_mask.resize(cells);
      step.factory_mask.resize(cells);
      stepper.WriteView(p, step.obs.data(), step.robot_mask.data(),
                        step.factory_mask.data(), scratch);
      step.robot.assign(robot.begin() + p * cells,
                        robot.begin() + (p + 1) * cells);
      step.factory.assign(factory.begin() + p * cells,
                          factory.begin() + (p + 1) * cells);
      step.log_prob = segment.log_prob(static_cast<int>(t * sides + k));
      step.value = segment.value(static_cast<int>(t * sides + k));
      step.sparse = t >= segment.dense_steps();
      out.steps.push_back(std::move(step));
      ++k;
    }
    rl::CurriculumPhase phase;
    phase.sparse = t >= segment.dense_steps();
    const rl::GameStepOutcome outcome =
        stepper.Step({&robot[0], &robot[cells]}, {&factory[0], &factory[cells]},
                     phase);
    for (size_t i = first; i < out.steps.size(); ++i) {
      out.steps[i].reward = outcome.rewards[out.steps[i].player];
      out.steps[i].done = outcome.result.done;
    }
  }
  if (absl::Status rest = reader.Finish(); !rest.ok()) {
    return Refuse(RejectReason::kMalformed, reason,
                  std::string(rest.message()));
  }
  if (lux::GameHash(stepper.game()) != segment.end_state_hash()) {
    return Refuse(RejectReason::kEndHash, reason,
                  "the replayed game ends in another state than the actor's");
  }
  if (!stepper.game().done()) {
    // The learner bootstraps a cut segment with V of the state after it.
    std::vector<uint32_t> robot_mask(cells);
    std::vector<uint8_t> factory_mask(cells);
    for (int p = 0; p < 2; ++p) {
      if ((segment.learner_sides() & (1u << p)) == 0) continue;
      std::vector<float>& obs = out.end_obs.emplace_back(spec.obs_floats());
      stepper.WriteView(p, obs.data(), robot_mask.data(), factory_mask.data(),
                        scratch);
    }
  }
  out.end_game.emplace(stepper.game());
  return out;
}

}  // namespace luxrl::trajectory
