#include "actor/actor.h"

#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <deque>
#include <map>
#include <optional>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "actor/evaluator.h"
#include "actor/league_opponents.h"
#include "common/config/run_config.h"
#include "common/net/zmq_util.h"
#include "common/nn/policy_net.h"
#include "common/rollout/policy.h"
#include "common/rollout/rollout_worker.h"
#include "common/rollout/segment_sink.h"
#include "common/trajectory/parameters.h"
#include "common/trajectory/segment.h"
#include "common/util/clock.h"
#include "common/util/seed.h"
#include "common/util/status_macros.h"
#include "league/anchors.h"
#include "league/client.h"
#include "proto/trajectory.pb.h"

namespace luxrl::actor {
namespace {

enum SeedPurpose : uint64_t {
  kSeedGames = 20,
  kSeedActions = 21,
  kSeedEvaluation = 22
};
// After a league call that got no answer, evaluation results wait this long
// before the next try (the rollout must not wait for a league that is down).
constexpr double kLeagueRetrySeconds = 10.0;

// Parameters larger than this are refused (a model is a few MB at most).
constexpr uint64_t kMaxParameterBytes = uint64_t{1} << 30;
// How long a stopping actor tries to hand its last segments over.
constexpr double kFinalSendSeconds = 3.0;

// The learner's policy with its act time measured.
class TimedPolicy final : public rollout::Policy {
 public:
  explicit TimedPolicy(rollout::Policy* inner) : inner_(inner) {}
  rollout::PolicyStep Act(const rollout::PlayerBatch& batch,
                          at::Generator& generator) override {
    const double t0 = util::MonotonicSeconds();
    rollout::PolicyStep step = inner_->Act(batch, generator);
    seconds_ += util::MonotonicSeconds() - t0;
    ++batches_;
    return step;
  }
  torch::Tensor Value(const rollout::PlayerBatch& batch) override {
    return inner_->Value(batch);
  }
  std::string Name() const override { return inner_->Name(); }
  double seconds() const { return seconds_; }
  int64_t batches() const { return batches_; }

 private:
  rollout::Policy* inner_;
  double seconds_ = 0;
  int64_t batches_ = 0;
};

}  // namespace

struct Actor::Impl {
  ActorOptions options;
  zmq::context_t context{1};
  std::optional<net::Socket> push, sub, dealer;
  std::unique_ptr<league::LeagueClient> league_client;
  std::shared_ptr<const net::CurveKeys> curve;  // null = plain TCP
  std::unique_ptr<LeagueOpponentSource> opponents;
  // Evaluation games (RunConfig.evaluation): their results go to learner
  // rank 0 alone (its own PUSH), which logs them.
  std::unique_ptr<Evaluator> evaluator;
  std::optional<net::Socket> eval_push;
  std::deque<std::string> eval_outbox;
  int64_t last_eval_round = -1;
  int32_t last_eval_every = 0;  // the schedule last_eval_round is of
  // Evaluation games rated in the league against the anchors' entries
  // (found by player id; looked up again at most every 10 s while one is
  // missing).
  std::map<std::string, int64_t> anchor_entries;
  double anchors_looked_up = -1e9;
  std::deque<league::Report> eval_reports;
  double eval_league_retry_at = 0;  // no league call before (monotonic s)

  nn::ModelShape shape;
  nn::PolicyNet net{nullptr};
  trajectory::ParameterInfo params;  // of the loaded weights
  bool have_params = false;
  std::unique_ptr<rollout::NetPolicy> net_policy;
  std::unique_ptr<TimedPolicy> learner;
  std::unique_ptr<rollout::RolloutWorker> worker;
  std::unique_ptr<rollout::SegmentSink> sink;
  std::deque<std::string> outbox;  // serialized segments not yet sent
  bool started = false;
  uint64_t incarnation = 0;  // random per process

  ActorCounters counters;
  double last_heard = -1e9;   // parameters received
  double last_request = -1e9;
  int request_backoff_ms = 0;
  double last_status = 0;
  int64_t status_steps = 0;
  double status_time = 0;
  double status_act_seconds = 0;
  int64_t status_act_batches = 0;
  std::string waiting_for;  // what the actor waits for, for the status line

  void Say(const std::string& line) {
    if (options.console == nullptr) return;
    *options.console << "actor " << options.actor_id << ": " << line << "\n";
    options.console->flush();
  }

  absl::Status Init();
  absl::Status Adopt(trajectory::DecodedParameters decoded);
  // Takes the newest version waiting on the SUB socket (if any).
  absl::Status PollParameters();
  // Asks the learner for its current version (if it is time to).
  absl::Status MaybeRequest(double now);
  absl::Status HandleParameterFrames(const net::Frames& frames, size_t first);
  // Sends the outbox; waits (up to `deadline`, counting blocked time) while
  // the learner does not take it. Returns when empty, stopped, or past
  // the deadline.
  void SendOutbox(const std::atomic<bool>& stop, double deadline);
  void MaybeStatus(double now, bool force);
  // " | no word from the learner for N s (retrying)" after
  // actor.learner_silence_seconds without one, else "".
  std::string Silence(double now) const {
    const double silent = now - last_heard;
    if (!have_params || silent < options.config.actor().learner_silence_seconds()) {
      return "";
    }
    return absl::StrFormat(" | no word from the learner for %.0f s (retrying %s)",
                           silent,
                           options.config.cluster().parameter_request_endpoint());
  }
  // Queues finished evaluation games and sends what rank 0 takes at once.
  void SendEvaluations();
  void QueueEvaluations(std::vector<proto::Segment> results);
  // Sends queued results while rank 0 takes them, waiting up to `deadline`.
  void SendEvaluationOutbox(double deadline);
  // Reports them to the league as games of the learner's entry against the
  // anchor's.
  void RateEvaluations(const std::vector<proto::Segment>& games);
};

absl::Status Actor::Impl::Init() {
  const proto::RunConfig& c = options.config;
  if (c.actor().torch_threads() > 0) {
    at::set_num_threads(c.actor().torch_threads());
  }
  ASSIGN_OR_RETURN(shape, config::ModelShapeOf(c));
  net = nn::PolicyNet(shape);
  // A data-parallel learner has one segment endpoint per rank; segments go
  // round-robin to the ranks that have room (PUSH).
  const std::vector<std::string> segment_endpoints =
      absl::StrSplit(c.cluster().segment_endpoint(), ',', absl::SkipEmpty());
  if (segment_endpoints.empty()) {
    return absl::InvalidArgumentError(
        "actor: cluster.segment_endpoint names no endpoint");
  }
  std::vector<const std::string*> to_check = {
      &c.cluster().parameter_endpoint(),
      &c.cluster().parameter_request_endpoint(), &c.league().endpoint()};
  for (const std::string& e : segment_endpoints) to_check.push_back(&e);
  for (const std::string* e : to_check) {
    absl::StatusOr<net::Endpoint> parsed = net::ParseEndpoint(*e);
    if (!parsed.ok()) return parsed.status();
    if (parsed->transport == "tcp" && (parsed->port == "0" || parsed->port == "*")) {
      return absl::InvalidArgumentError(absl::StrCat(
          "actor: ", *e, " names no port; pass the learner's bound endpoint "
          "(its run folder's learner.endpoints)"));
    }
  }
  ASSIGN_OR_RETURN(curve, net::LoadCurveKeysIfSet(c.cluster().curve_keys_dir()));
  net::SocketOptions push_options;
  push_options.curve = curve;
  push_options.send_high_water_mark = c.actor().send_high_water_mark();
  push_options.linger_ms = 0;
  push_options.send_buffer_bytes = 4096;
  ASSIGN_OR_RETURN(net::Socket p, net::Socket::Create(context, zmq::socket_type::push,
                                                      push_options));
  for (const std::string& e : segment_endpoints) RETURN_IF_ERROR(p.Connect(e));
  push.emplace(std::move(p));
  net::SocketOptions sub_options;
  sub_options.max_message_bytes = static_cast<int64_t>(kMaxParameterBytes);
  sub_options.receive_high_water_mark = 4;
  sub_options.curve = curve;
  ASSIGN_OR_RETURN(net::Socket s, net::Socket::Create(context, zmq::socket_type::sub,
                                                      sub_options));
  RETURN_IF_ERROR(s.Subscribe(""));
  RETURN_IF_ERROR(s.Connect(c.cluster().parameter_endpoint()));
  sub.emplace(std::move(s));

  rollout::NetPolicy::ValueTransform to_env_scale =
      [this](const torch::Tensor& v) {
        return v * params.value_norm_std + params.value_norm_mean;
      };
  net_policy = std::make_unique<rollout::NetPolicy>(
      net, c.ppo().sum_all_components(), std::move(to_env_scale), "learner");
  learner = std::make_unique<TimedPolicy>(net_policy.get());

  league::ClientOptions league_options;
  league_options.endpoint = c.league().endpoint();
  league_options.timeout_ms = 2000;
  league_options.curve = curve;
  league_options.client_name = absl::StrCat("actor-", options.actor_id);
  ASSIGN_OR_RETURN(league_client,
                   league::LeagueClient::Connect(context, league_options));
  LeagueOpponentOptions o;
  o.client = league_client.get();
  o.mixture = c.self_play().mixture();
  o.shape = shape;
  o.sum_all_components = c.ppo().sum_all_components();
  o.report_batch = c.actor().report_batch();
  o.report_every_seconds = c.actor().report_every_seconds();
  o.max_buffered = std::max(10000, c.actor().report_batch());
  ASSIGN_OR_RETURN(opponents,
                   LeagueOpponentSource::Create(std::move(o), learner.get()));

  ASSIGN_OR_RETURN(rl::BatchedEnvConfig env_config, config::BatchedEnvConfigOf(c));
  // A restarted actor (same id) must not replay its predecessor's maps nor
  // reuse its game ids (the learner keys running returns by them).
  std::random_device device;
  incarnation = (uint64_t{device()} << 32 | device()) & 0xffffffffULL;
  env_config.seed = util::MixSeed(util::MixSeed(c.env().seed(), options.actor_id,
                                                kSeedGames),
                                  incarnation, kSeedGames);
  if (!config::EvaluationAnchors(c).empty()) {
    EvaluatorOptions eo;
    eo.config = c;
    eo.actor_id = options.actor_id;
    // A restarted actor must not replay its predecessor's evaluation games
    // (the learner would count them twice).
    eo.seed = util::MixSeed(c.env().seed(), incarnation, kSeedEvaluation);
    ASSIGN_OR_RETURN(evaluator, Evaluator::Create(std::move(eo)));
    net::SocketOptions eval_options;
    eval_options.send_high_water_mark = 1000;
    eval_options.linger_ms = 1000;  // the last results, at exit
    eval_options.curve = curve;
    ASSIGN_OR_RETURN(net::Socket ep, net::Socket::Create(
                                         context, zmq::socket_type::push,
                                         eval_options));
    RETURN_IF_ERROR(ep.Connect(segment_endpoints.front()));
    eval_push.emplace(std::move(ep));
  }

  ASSIGN_OR_RETURN(std::unique_ptr<rl::BatchedEnv> env,
                   rl::BatchedEnv::Create(env_config));
  const int num_envs = env->num_envs();
  rollout::SegmentSink::Options sink_options;
  sink_options.segment_steps = c.actor().segment_steps();
  sink_options.actor_id = options.actor_id;
  sink_options.model_fingerprint = config::ModelFingerprint(c);
  sink_options.first_game_id = incarnation << 32;
  worker = std::make_unique<rollout::RolloutWorker>(std::move(env), learner.get(),
                                                    opponents.get());
  sink = std::make_unique<rollout::SegmentSink>(
      worker->env().spec(), num_envs, sink_options,
      [this](proto::Segment&& segment) {
        outbox.push_back(segment.SerializeAsString());
      });
  return absl::OkStatus();
}

absl::Status Actor::Impl::Adopt(trajectory::DecodedParameters decoded) {
  const trajectory::ParameterInfo& info = decoded.info;
  if (info.model_fingerprint != config::ModelFingerprint(options.config)) {
    ++counters.bad_parameters;
    Say("refused parameters of another model (config differs from the "
        "learner's)");
    return absl::OkStatus();
  }
  const bool new_run = have_params && info.run_id != params.run_id;
  // A restarted learner may resume from a checkpoint older than the version
  // held here: its versions count, lower or not (waiting for it to pass the
  // old number would stall the run: it drops the segments of versions it
  // never had, so without fresh ones it never gets there).
  const bool restarted_learner =
      have_params && !new_run && info.learner_start != params.learner_start;
  if (have_params && !new_run && !restarted_learner &&
      info.version <= params.version) {
    return absl::OkStatus();  // nothing newer
  }
  nn::PolicyNet loaded(shape);
  if (absl::Status s = nn::DeserializeWeights(loaded, decoded.weights); !s.ok()) {
    ++counters.bad_parameters;
    Say(absl::StrCat("refused parameters version ", info.version, ": ",
                     s.message()));
    return absl::OkStatus();
  }
  if (started) {
    if (new_run) {
      // The old run's segments would only be dropped.
      sink->Discard();
      outbox.clear();
      ++counters.run_changes;
      Say(absl::StrFormat("new run %016x (was %016x): dropped the old run's "
                          "segments and weights",
                          info.run_id, params.run_id));
    } else if (restarted_learner && info.version < params.version) {
      // Played with weights the learner lost; it would drop them.
      const size_t unsent = outbox.size();
      sink->Discard();
      outbox.clear();
      ++counters.learner_rollbacks;
      Say(absl::StrCat("the learner restarted at version ", info.version,
                       " (this actor had ", params.version, "): dropped ",
                       unsent, " unsent segment(s) and the open ones"));
    } else {
      sink->Flush(worker->env());
    }
  }
  {
    torch::NoGradGuard no_grad;
    const std::vector<torch::Tensor> src = loaded->parameters();
    std::vector<torch::Tensor> dst = net->parameters();
    for (size_t i = 0; i < dst.size(); ++i) dst[i].copy_(src[i]);
    const std::vector<torch::Tensor> src_b = loaded->buffers();
    std::vector<torch::Tensor> dst_b = net->buffers();
    for (size_t i = 0; i < dst_b.size(); ++i) dst_b[i].copy_(src_b[i]);
  }
  if (new_run || info.eval_every_updates != last_eval_every) {
    last_eval_round = -1;
    last_eval_every = info.eval_every_updates;
  }
  if (evaluator != nullptr && info.eval_every_updates > 0) {
    const int64_t round = info.version / info.eval_every_updates;
    if (round > last_eval_round) {
      last_eval_round = round;
      // `loaded` is the version's own copy of the weights.
      evaluator->Schedule(
          {info.run_id, info.version, info.learner_entry_id, loaded});
      Say(absl::StrCat("evaluating version ", info.version, " against ",
                       options.config.evaluation().anchors()));
    }
  }
  params = info;
  have_params = true;
  ++counters.versions;
  counters.policy_version = info.version;
  sink->set_run_id(info.run_id);
  sink->set_learner_start(info.learner_start);
  sink->set_policy_version(info.version);
  opponents->set_learner_entry(info.learner_entry_id);
  worker->env().set_env_steps(info.env_steps);
  if (!started) {
    RETURN_IF_ERROR(worker->Reset(options.config.env().stagger_turns()));
    started = true;
    Say(absl::StrFormat("playing with version %d of run %016x", info.version,
                        info.run_id));
  }
  return absl::OkStatus();
}

absl::Status Actor::Impl::HandleParameterFrames(const net::Frames& frames,
                                                size_t first) {
  if (frames.size() <= first) return absl::OkStatus();  // none yet
  std::vector<std::string_view> views;
  for (size_t i = first; i < frames.size(); ++i) {
    views.push_back(net::FrameView(frames[i]));
  }
  absl::StatusOr<trajectory::DecodedParameters> decoded =
      trajectory::DecodeParameters(views, kMaxParameterBytes);
  if (!decoded.ok()) {
    ++counters.bad_parameters;
    Say(absl::StrCat("refused a parameter message: ",
                     decoded.status().message()));
    return absl::OkStatus();
  }
  last_heard = util::MonotonicSeconds();
  return Adopt(*std::move(decoded));
}

absl::Status Actor::Impl::PollParameters() {
  // Only the newest waiting version matters.
  std::optional<net::Frames> newest;
  while (true) {
    absl::StatusOr<net::Frames> frames = sub->Receive(0);
    if (!frames.ok()) break;
    newest = *std::move(frames);
  }
  if (newest.has_value()) return HandleParameterFrames(*newest, 0);
  return absl::OkStatus();
}

absl::Status Actor::Impl::MaybeRequest(double now) {
  const proto::ActorConfig& a = options.config.actor();
  if (have_params && now - last_heard < a.heartbeat_seconds()) {
    return absl::OkStatus();
  }
  if (now - last_request < request_backoff_ms / 1000.0) return absl::OkStatus();
  last_request = now;
  if (!dealer.has_value()) {
    net::SocketOptions o;
    o.max_message_bytes = static_cast<int64_t>(kMaxParameterBytes);
    o.curve = curve;
    ASSIGN_OR_RETURN(net::Socket d, net::Socket::Create(context, zmq::socket_type::dealer, o));
    RETURN_IF_ERROR(d.Connect(options.config.cluster().parameter_request_endpoint()));
    dealer.emplace(std::move(d));
  }
  proto::ParametersRequest request;
  request.set_protocol_version(trajectory::kTrajectoryProtocolVersion);
  request.set_actor_id(options.actor_id);
  request.set_have_version(have_params ? params.version : -1);
  request.set_have_learner_start(have_params ? params.learner_start : 0);
  const std::string bytes = request.SerializeAsString();
  absl::Status sent = dealer->SendStrings({"", bytes}, 0);
  absl::StatusOr<net::Frames> reply =
      sent.ok() ? dealer->Receive(std::max(200, request_backoff_ms))
                : absl::StatusOr<net::Frames>(sent);
  if (!reply.ok() || reply->empty() || reply->front().size() != 0) {
    // Nobody answered: a fresh socket, so that a late reply cannot be taken
    // for the answer to the next request.
    dealer.reset();
    request_backoff_ms =
        std::min(a.retry_max_ms(), std::max(a.retry_initial_ms(),
                                            request_backoff_ms * 2));
    waiting_for = absl::StrCat("the learner at ",
                               options.config.cluster().parameter_request_endpoint());
    if (!have_params) {
      Say(absl::StrCat("waiting for ", waiting_for, " (retry in ",
                       request_backoff_ms, " ms)"));
    }
    return absl::OkStatus();
  }
  request_backoff_ms = 0;
  waiting_for.clear();
  if (reply->size() == 1) {
    last_heard = now;  // the learner is there but has no version yet
    return absl::OkStatus();
  }
  return HandleParameterFrames(*reply, 1);
}

void Actor::Impl::SendOutbox(const std::atomic<bool>& stop, double deadline) {
  bool said = false;
  while (!outbox.empty()) {
    net::Frames frames;
    frames.emplace_back(outbox.front().data(), outbox.front().size());
    const double t0 = util::MonotonicSeconds();
    const absl::Status sent = push->Send(frames, 200);
    if (sent.ok()) {
      counters.bytes_sent += static_cast<int64_t>(outbox.front().size());
      ++counters.segments_sent;
      outbox.pop_front();
      continue;
    }
    counters.blocked_seconds += util::MonotonicSeconds() - t0;
    if (!said && counters.blocked_seconds > 0) {
      waiting_for = absl::StrCat("the learner at ",
                                 options.config.cluster().segment_endpoint(),
                                 " to take segments");
      said = true;
    }
    if (stop.load() || util::MonotonicSeconds() >= deadline) return;
    // Parameters may change meanwhile (the learner is slow, not gone).
    PollParameters().IgnoreError();
  }
  if (said) waiting_for.clear();
}

void Actor::Impl::SendEvaluations() {
  if (evaluator == nullptr) return;
  QueueEvaluations(evaluator->TakeResults());
  SendEvaluationOutbox(0);
}

void Actor::Impl::QueueEvaluations(std::vector<proto::Segment> results) {
  for (proto::Segment& s : results) {
    if (eval_outbox.size() >= 1000) eval_outbox.pop_front();  // bounded
    eval_outbox.push_back(s.SerializeAsString());
  }
  RateEvaluations(results);
}

void Actor::Impl::SendEvaluationOutbox(double deadline) {
  while (!eval_outbox.empty()) {
    net::Frames frames;
    frames.emplace_back(eval_outbox.front().data(), eval_outbox.front().size());
    const int wait_ms = static_cast<int>(
        std::max(0.0, 1000 * (deadline - util::MonotonicSeconds())));
    if (!eval_push->Send(frames, wait_ms).ok()) return;  // later
    ++counters.evaluation_games;
    eval_outbox.pop_front();
  }
}

void Actor::Impl::RateEvaluations(const std::vector<proto::Segment>& games) {
  const double now = util::MonotonicSeconds();
  if (games.empty() && (eval_reports.empty() || now < eval_league_retry_at)) {
    return;
  }
  for (const proto::Segment& s : games) {
    const proto::EvaluationGame& e = s.evaluation();
    if (e.learner_entry_id() < 0) continue;  // no snapshot to rate yet
    if (!anchor_entries.count(e.anchor()) && now - anchors_looked_up > 10 &&
        now >= eval_league_retry_at) {
      anchors_looked_up = now;
      absl::StatusOr<std::vector<proto::EntryMsg>> pool =
          league_client->ListPool();
      if (!pool.ok()) eval_league_retry_at = now + kLeagueRetrySeconds;
      if (pool.ok()) {
        for (const proto::EntryMsg& entry : *pool) {
          std::optional<std::string> agent =
              league::ScriptedAgentOfPlayerId(entry.player_id());
          if (entry.anchor() && agent.has_value()) {
            anchor_entries[*agent] = entry.id();
          }
        }
      }
    }
    auto it = anchor_entries.find(e.anchor());
    if (it == anchor_entries.end()) continue;  // not registered: unrated
    const int learner = s.learner_sides() == 1 ? 0 : 1;
    league::Report r;
    r.a = e.learner_entry_id();
    r.b = it->second;
    r.outcome = e.winner() == -1        ? league::Outcome::kDraw
                : e.winner() == learner ? league::Outcome::kWin
                                        : league::Outcome::kLoss;
    if (eval_reports.size() >= 1000) eval_reports.pop_front();
    eval_reports.push_back(r);
  }
  if (eval_reports.empty() || now < eval_league_retry_at) return;
  const std::vector<league::Report> batch(eval_reports.begin(),
                                          eval_reports.end());
  absl::StatusOr<std::vector<absl::Status>> sent = league_client->Report(batch);
  if (!sent.ok()) {  // kept for later
    eval_league_retry_at = now + kLeagueRetrySeconds;
    return;
  }
  eval_reports.clear();
  for (const absl::Status& one : *sent) {
    if (one.ok()) ++counters.evaluation_rated;
  }
}

void Actor::Impl::MaybeStatus(double now, bool force) {
  const double every = options.config.actor().status_every_seconds();
  if (!force && now - last_status < every) return;
  const double dt = std::max(1e-9, now - status_time);
  const int64_t steps = counters.steps - status_steps;
  const double act_s = learner->seconds() - status_act_seconds;
  const int64_t batches = learner->batches() - status_act_batches;
  const LeagueOpponentSource::Counters& lc = opponents->counters();
  const int num_envs = worker->env().num_envs();
  const std::string evaluation =
      evaluator == nullptr
          ? std::string()
          : absl::StrCat(" | evaluation games ", counters.evaluation_games,
                         " (", counters.evaluation_rated, " rated)");
  Say(absl::StrFormat(
      "games %d | %.0f env-steps/s | learner inference %.1f ms/batch (%.0f%%) "
      "| segments %d (%.1f MB) | version %d | blocked %.1fs | league: %d "
      "fetched, %d reported, %d rejected, %d self%s%s%s%s",
      counters.games, steps * num_envs / dt,
      batches > 0 ? 1e3 * act_s / batches : 0.0, 100.0 * act_s / dt,
      counters.segments_sent, counters.bytes_sent / 1e6, counters.policy_version,
      counters.blocked_seconds, lc.fetches, lc.reported, lc.rejected,
      lc.self_fallbacks,
      evaluation.c_str(),
      waiting_for.empty() ? "" : " | waiting for ",
      waiting_for.empty() ? "" : waiting_for.c_str(), Silence(now)));
  if (!opponents->last_error().empty() && lc.transport_errors > 0) {
    Say(absl::StrCat("league: ", opponents->last_error()));
  }
  last_status = now;
  status_time = now;
  status_steps = counters.steps;
  status_act_seconds = learner->seconds();
  status_act_batches = learner->batches();
}

Actor::Actor(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Actor::~Actor() = default;

absl::StatusOr<std::unique_ptr<Actor>> Actor::Create(const ActorOptions& options) {
  RETURN_IF_ERROR(config::ValidateRunConfig(options.config));
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  RETURN_IF_ERROR(impl->Init());
  return std::unique_ptr<Actor>(new Actor(std::move(impl)));
}

ActorCounters Actor::counters() const { return impl_->counters; }

absl::Status Actor::Run(int64_t max_steps) {
  Impl& m = *impl_;
  at::Generator generator = at::make_generator<at::CPUGeneratorImpl>(
      util::MixSeed(util::MixSeed(m.options.config.env().seed(),
                                  m.options.actor_id, kSeedActions),
                    m.incarnation, kSeedActions));
  m.status_time = m.last_status = util::MonotonicSeconds();
  m.Say(absl::StrCat("segments to ", m.options.config.cluster().segment_endpoint(),
                     ", parameters from ",
                     m.options.config.cluster().parameter_endpoint(),
                     ", league ", m.options.config.league().endpoint()));
  int64_t steps = 0;
  while (!stop_.load() && (max_steps <= 0 || steps < max_steps)) {
    const double now = util::MonotonicSeconds();
    RETURN_IF_ERROR(m.PollParameters());
    RETURN_IF_ERROR(m.MaybeRequest(now));
    if (!m.have_params) {
      // Nothing to play with yet: wait for a published version.
      absl::StatusOr<net::PollResult> ready = net::PollSocketAndFd(*m.sub, -1, 200);
      if (!ready.ok()) return ready.status();
      m.MaybeStatus(util::MonotonicSeconds(), false);
      continue;
    }
    ASSIGN_OR_RETURN(rollout::RolloutStats stats,
                     m.worker->Collect(1, generator, m.sink.get()));
    ++steps;
    ++m.counters.steps;
    m.counters.games += static_cast<int64_t>(stats.episodes.size());
    // Back-pressure: no next step while more than two steps' worth of
    // segments wait (a slow learner makes the actor wait, memory stays
    // bounded); the waiting is cut into slices to keep parameters, league
    // reports and the status line moving.
    const size_t max_outbox = 2 * static_cast<size_t>(m.worker->env().num_envs());
    do {
      m.SendOutbox(stop_, util::MonotonicSeconds() + 1.0);
      m.SendEvaluations();
      m.opponents->MaybeFlush();
      m.MaybeStatus(util::MonotonicSeconds(), false);
    } while (!stop_.load() && m.outbox.size() > max_outbox);
  }
  // Stopping: the open segments go out as they are, results to the league.
  if (m.started) m.sink->Flush(m.worker->env());
  std::atomic<bool> never{false};
  m.SendOutbox(never, util::MonotonicSeconds() + kFinalSendSeconds);
  if (!m.outbox.empty()) {
    m.Say(absl::StrCat(m.outbox.size(), " segment(s) not sent: the learner "
                       "did not take them"));
  }
  // The evaluation game in progress is dropped; the finished ones go out
  // (for up to a second: rank 0 may be gone).
  if (m.evaluator != nullptr) {
    std::vector<proto::Segment> last = m.evaluator->Finish();
    m.evaluator.reset();
    m.QueueEvaluations(std::move(last));
    m.SendEvaluationOutbox(util::MonotonicSeconds() + 1.0);
  }
  if (absl::Status flushed = m.opponents->Flush(); !flushed.ok()) {
    m.Say(absl::StrCat("results not reported: ", flushed.message()));
  }
  m.MaybeStatus(util::MonotonicSeconds(), true);
  return absl::OkStatus();
}

}  // namespace luxrl::actor
