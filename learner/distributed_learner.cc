#include "learner/distributed_learner.h"

#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <limits>
#include <mutex>
#include <optional>
#include <random>
#include <set>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/agents/match.h"
#include "common/config/run_config.h"
#include "common/config/text_config.h"
#include "common/metrics/metrics_log.h"
#include "common/net/zmq_util.h"
#include "common/rollout/policy.h"
#include "common/trajectory/parameters.h"
#include "common/trajectory/segment.h"
#include "common/util/clock.h"
#include "common/util/fnv.h"
#include "common/util/seed.h"
#include "common/util/status_macros.h"
#include "league/anchors.h"
#include "league/client.h"
#include "learner/collectives.h"
#include "learner/ppo.h"
#include "learner/segment_batch.h"
#include "learner/trainer.h"
#include "proto/trajectory.pb.h"

namespace luxrl::learner {
namespace {

// Drop reasons, in metrics.csv's column order.
constexpr const char* kDropReasons[] = {
    "unparsable",     "protocol_version", "run_id",    "fingerprint",
    "future_version", "policy_lag",       "malformed", "bad_state",
    "end_hash",       "lost_version"};

enum SeedPurpose : uint64_t { kSeedShuffle = 10, kSeedWeights = 3 };

std::string ReasonOf(trajectory::RejectReason reason) {
  // A failed replay always names its reason; kNone would be a bug there.
  return reason == trajectory::RejectReason::kNone
             ? "malformed"
             : std::string(trajectory::RejectReasonName(reason));
}

double Percentile(std::vector<int64_t> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  const size_t i = static_cast<size_t>(
      std::min<double>(v.size() - 1, std::floor(q * (v.size() - 1) + 0.5)));
  return static_cast<double>(v[i]);
}

net::Frames FramesOf(const std::vector<std::string>& parts) {
  net::Frames frames;
  for (const std::string& p : parts) frames.emplace_back(p.data(), p.size());
  return frames;
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// One update's figures.
struct LearnerLog {
  int64_t update = 0, env_steps = 0;
  double sps = 0, segments_per_s = 0, bytes_per_step = 0;
  double lag_p50 = 0, lag_p95 = 0, lag_max = 0;
  int64_t queue_depth = 0;
  std::map<std::string, int64_t> dropped;
  std::set<uint64_t> actors;  // whose segments went into this update
  // Actors heard from (segments, requests) within actor_live_seconds, and
  // all ever heard from by this learner process.
  int64_t actors_live = 0, actors_known = 0;
  int64_t episodes = 0;
  double episode_return = 0, episode_length = 0, win_rate = 0, ice_dug = 0,
         water_made = 0;
  double learning_rate = 0;
  UpdateStats ppo;
  double value_norm_mean = 0, value_norm_std = 1;
  int64_t learner_entry = -1;
  // The league after the newest snapshot (rank 0; NaN until known): its
  // entries, the expose (mu - 3 sigma) of the best non-anchor and of this
  // learner's newest snapshot that has played games.
  double league_pool_size = kNaN, league_top_expose = kNaN,
         league_learner_expose = kNaN;
  double wait_seconds = 0, replay_seconds = 0, replay_us_per_step = 0,
         update_seconds = 0;
  // Evaluation against the scripted anchors (their names fix the columns):
  // the newest round with results.
  struct Eval {
    std::string anchor;
    int64_t games = 0;
    double win_rate = kNaN, low = kNaN, high = kNaN;
  };
  std::vector<Eval> eval;
  double eval_version = kNaN;  // the oldest version evaluated in the round
};

std::vector<std::pair<std::string, double>> Metrics(const LearnerLog& l) {
  std::vector<std::pair<std::string, double>> m = {
      {"update", static_cast<double>(l.update)},
      {"env_steps", static_cast<double>(l.env_steps)},
      {"sps", l.sps},
      {"segments_per_s", l.segments_per_s},
      {"bytes_per_step", l.bytes_per_step},
      {"lag_p50", l.lag_p50},
      {"lag_p95", l.lag_p95},
      {"lag_max", l.lag_max},
      {"queue_depth", static_cast<double>(l.queue_depth)},
      {"actors", static_cast<double>(l.actors.size())},
      {"actors_live", static_cast<double>(l.actors_live)}};
  for (const char* reason : kDropReasons) {
    auto it = l.dropped.find(reason);
    m.push_back(
        {absl::StrCat("dropped_", reason),
         it == l.dropped.end() ? 0.0 : static_cast<double>(it->second)});
  }
  const std::vector<std::pair<std::string, double>> rest = {
      {"episodes", static_cast<double>(l.episodes)},
      {"episode_return", l.episode_return},
      {"episode_length", l.episode_length},
      {"win_rate", l.win_rate},
      {"ice_dug", l.ice_dug},
      {"water_made", l.water_made},
      {"learning_rate", l.learning_rate},
      {"policy_loss", l.ppo.policy_loss},
      {"value_loss", l.ppo.value_loss},
      {"entropy", l.ppo.entropy},
      {"approx_kl", l.ppo.approx_kl},
      {"clip_fraction", l.ppo.clip_fraction},
      {"grad_norm", l.ppo.grad_norm},
      {"explained_variance", l.ppo.explained_variance},
      {"value_norm_mean", l.value_norm_mean},
      {"value_norm_std", l.value_norm_std},
      {"learner_entry", static_cast<double>(l.learner_entry)},
      {"league_pool_size", l.league_pool_size},
      {"league_top_expose", l.league_top_expose},
      {"league_learner_expose", l.league_learner_expose},
      {"wait_seconds", l.wait_seconds},
      {"replay_seconds", l.replay_seconds},
      {"replay_us_per_step", l.replay_us_per_step},
      {"update_seconds", l.update_seconds}};
  m.insert(m.end(), rest.begin(), rest.end());
  if (!l.eval.empty()) m.push_back({"eval_version", l.eval_version});
  for (const LearnerLog::Eval& e : l.eval) {
    const std::string prefix = absl::StrCat("eval_", e.anchor, "_");
    m.push_back({prefix + "games", static_cast<double>(e.games)});
    m.push_back({prefix + "win_rate", e.win_rate});
    m.push_back({prefix + "low", e.low});
    m.push_back({prefix + "high", e.high});
  }
  return m;
}

// " | eval@V anchor 0.62 [0.45 0.77] n=24 ..." (nothing before results).
std::string EvalText(const LearnerLog& l) {
  if (std::isnan(l.eval_version)) return "";
  std::string text = absl::StrFormat(" | eval@%.0f", l.eval_version);
  for (const LearnerLog::Eval& e : l.eval) {
    if (e.games == 0) continue;
    absl::StrAppendFormat(&text, " %s %.2f [%.2f %.2f] n=%d", e.anchor,
                          e.win_rate, e.low, e.high, e.games);
  }
  return text;
}

// Evaluation games against one anchor in one round.
struct EvalTally {
  int64_t games = 0, wins = 0, draws = 0;
};

struct Incoming {
  proto::Segment segment;
  size_t bytes = 0;
};

// FNV-1a over the bytes of every parameter and buffer and the value
// statistics: equal on all ranks exactly when the replicas are identical.
uint64_t ReplicaChecksum(nn::PolicyNet& net, const ValueNormalizer* norm) {
  uint64_t hash = util::kFnv64OffsetBasis;
  auto add = [&hash](const torch::Tensor& t) {
    const torch::Tensor c = t.detach().to(torch::kCPU).contiguous();
    hash = util::Fnv1a64(
        std::string_view(static_cast<const char*>(c.data_ptr()),
                         static_cast<size_t>(c.numel() * c.element_size())),
        hash);
  };
  for (const auto& p : net->named_parameters(/*recurse=*/true)) add(p.value());
  for (const auto& b : net->named_buffers(/*recurse=*/true)) add(b.value());
  if (norm != nullptr) {
    const ValueNormMoments& m = norm->moments();
    const double v[3] = {m.mean, m.mean_sq, m.debias};
    hash = util::Fnv1a64(
        std::string_view(reinterpret_cast<const char*>(v), sizeof(v)), hash);
  }
  return hash;
}

std::string Hex(uint64_t v) { return absl::StrFormat("%016x", v); }

// The config with the fields that may differ between ranks (where each
// binds, logs and finds the league) cleared: the rest must be equal.
std::string TrainingConfigText(const proto::RunConfig& c) {
  proto::RunConfig t = c;
  t.clear_cluster();
  t.clear_logging();
  t.clear_league();
  return config::ToTextConfig(t);
}

// "tcp://host:P" -> "tcp://host:(P + offset)" for P != 0; other transports
// get a suffix, so that ranks on one machine do not collide.
absl::StatusOr<std::string> RankEndpoint(const std::string& endpoint,
                                         int offset) {
  if (offset == 0) return endpoint;
  const size_t colon = endpoint.rfind(':');
  if (endpoint.rfind("tcp://", 0) != 0 || colon == std::string::npos) {
    return absl::StrCat(endpoint, "-", offset);
  }
  int port = 0;
  if (!absl::SimpleAtoi(endpoint.substr(colon + 1), &port) || port < 0 ||
      port > 65535) {
    return absl::InvalidArgumentError(absl::StrCat(
        "cluster.segment_endpoint \"", endpoint, "\" has no valid port"));
  }
  if (port == 0) return endpoint;
  if (port + offset > 65535) {
    return absl::InvalidArgumentError(
        absl::StrCat("cluster.segment_endpoint port ", port, " + local rank ",
                     offset, " is above 65535"));
  }
  return absl::StrCat(endpoint.substr(0, colon + 1), port + offset);
}

// Adam's moments follow the parameters to the learner's device (a resumed
// checkpoint's state is read onto the CPU).
void MoveOptimizerState(torch::optim::Adam& optimizer,
                        const torch::Device& device) {
  for (auto& [key, st] : optimizer.state()) {
    auto& adam = static_cast<torch::optim::AdamParamState&>(*st);
    if (adam.exp_avg().defined()) adam.exp_avg(adam.exp_avg().to(device));
    if (adam.exp_avg_sq().defined()) {
      adam.exp_avg_sq(adam.exp_avg_sq().to(device));
    }
    if (adam.max_exp_avg_sq().defined()) {
      adam.max_exp_avg_sq(adam.max_exp_avg_sq().to(device));
    }
  }
}

}  // namespace

struct DistributedLearner::Impl {
  DistributedLearnerOptions options;
  util::FileSystem* files = nullptr;
  TrainerState state;
  LearnerEndpoints endpoints;
  std::string run_dir;
  // Data-parallel ranks (nullptr with one).
  int rank = 0, world = 1;
  std::unique_ptr<Collectives> collectives;
  std::atomic<bool> peer_stop{false};  // some rank asked to stop
  std::atomic<bool> peer_lost{false};
  std::string peer_lost_message;  // guarded by mu
  // False when a collective failed part-way through an update (the weights
  // may hold half of it): no checkpoint from them.
  bool replicas_consistent = true;
  bool watchdog_running = false;
  double deadline = std::numeric_limits<double>::infinity();
  torch::Device device{torch::kCPU};

  zmq::context_t context{1};
  std::optional<net::Socket> pull, router, pub;
  std::unique_ptr<league::LeagueClient> league;
  std::shared_ptr<const net::CurveKeys> curve;  // null = plain TCP

  nn::PolicyNet net{nullptr};
  std::unique_ptr<torch::optim::Adam> optimizer;
  std::unique_ptr<ValueNormalizer> value_norm;
  std::unique_ptr<rollout::NetPolicy> policy;  // for values
  std::optional<rl::Spec> spec;
  rl::GameStepOptions step_options;
  lux::EnvConfig env_config;
  std::unique_ptr<SegmentBatcher> batcher;
  std::unique_ptr<RolloutStorage> storage;
  std::unique_ptr<metrics::MetricsLog> metrics_log;
  // The league's figures for metrics.csv, refreshed after each snapshot.
  double league_pool_size = kNaN, league_top_expose = kNaN,
         league_learner_expose = kNaN;
  int64_t last_checkpoint_update = -1;
  bool snapshot_pending = false;
  double last_update_end = 0;

  // Evaluation results by round (version / every_updates) and anchor, the
  // newest few rounds (rank 0; shared with the intake thread, under mu).
  std::vector<std::string> eval_anchors;
  struct EvalRound {
    std::map<std::string, EvalTally> tallies;
    int64_t games = 0;
    int64_t min_version = std::numeric_limits<int64_t>::max();
    int64_t max_version = -1;
  };
  std::map<int64_t, EvalRound> eval_rounds;

  // Episodes in progress: (actor, game, player) -> the learner's return.
  std::map<std::tuple<uint64_t, uint64_t, int>, double> returns;

  // Shared with the intake thread.
  mutable std::mutex mu;
  std::condition_variable queue_cv;
  std::deque<Incoming> queue;
  std::shared_ptr<const std::vector<std::string>> parameter_frames;
  int64_t published_version = -1;  // of parameter_frames
  // When each actor was last heard from (MonotonicSeconds), under mu.
  std::map<uint64_t, double> actor_seen;
  IntakeCounters counters;
  std::atomic<int64_t> version{0};
  // This start of the learner: a random id (Parameters.learner_start) and
  // the update it started from (fresh: 0).
  uint64_t learner_start = 0;
  int64_t start_update = 0;
  std::atomic<bool> stop_intake{false};
  std::thread intake;

  void SeeActor(uint64_t actor_id) {
    std::lock_guard<std::mutex> lock(mu);
    actor_seen[actor_id] = util::MonotonicSeconds();
  }

  void Drop(const std::string& reason) {
    std::lock_guard<std::mutex> lock(mu);
    ++counters.dropped[reason];
  }

  void Say(const std::string& line) {
    if (options.console == nullptr) return;
    *options.console << (rank == 0 ? std::string("learner: ")
                                   : absl::StrCat("learner rank ", rank, ": "))
                     << line << "\n";
    options.console->flush();
  }

  absl::Status ConnectRanks();
  absl::Status ShareStartState();
  absl::Status CheckReplicas(bool report);
  absl::Status PeerFailure(const absl::Status& status);

  absl::Status Init();
  absl::Status FinishInit();
  absl::Status InitRunDir(bool* has_checkpoint);
  void IntakeLoop();
  void HandleSegment(const net::Frames& frames);
  void HandleEvaluation(const proto::Segment& s);
  void FillEvaluation(LearnerLog& log);
  void HandleRequest(net::Frames& frames);
  absl::Status Publish();
  absl::Status RegisterSnapshot();
  // Best effort: a league that does not answer keeps the last figures.
  void RefreshLeagueRatings();
  absl::Status AdoptSnapshot();
  // Registers the evaluation anchors missing from the league.
  absl::Status EnsureAnchors();
  bool anchors_pending = false;
  absl::Status SaveCheckpoint();
  absl::Status Update(const std::atomic<bool>& stop);
  void WriteLog(const LearnerLog& log);
};

absl::Status DistributedLearner::Impl::InitRunDir(bool* has_checkpoint) {
  *has_checkpoint = false;
  if (rank > 0) {
    // Its state comes from rank 0; its folder holds its own logs only.
    if (absl::Status made = files->CreateDir(run_dir); !made.ok()) {
      return absl::PermissionDeniedError(absl::StrCat(
          "cannot create rank folder ", run_dir, ": ", made.message()));
    }
    return absl::OkStatus();
  }
  const std::string checkpoint_dir = run_dir + "/checkpoints";
  if (absl::Status made = files->CreateDir(checkpoint_dir); !made.ok()) {
    return absl::PermissionDeniedError(absl::StrCat(
        "cannot create run folder ", checkpoint_dir, ": ", made.message()));
  }
  *has_checkpoint = HasCheckpoint(checkpoint_dir, files);
  if (*has_checkpoint && !options.resume) {
    return absl::FailedPreconditionError(
        absl::StrCat("run folder ", run_dir,
                     " already holds a run; pass --resume to continue it or "
                     "choose another logging.run_dir"));
  }
  if (!*has_checkpoint && options.resume) {
    return absl::NotFoundError(absl::StrCat("nothing to resume in ", run_dir,
                                            ": no checkpoint in ",
                                            checkpoint_dir));
  }
  const std::string probe = checkpoint_dir + "/.write_probe";
  if (absl::Status written = files->WriteFileAtomic(probe, "probe\n");
      !written.ok()) {
    return absl::PermissionDeniedError(
        absl::StrCat("checkpoint folder ", checkpoint_dir,
                     " is not writable: ", written.message()));
  }
  files->Delete(probe).IgnoreError();
  return absl::OkStatus();
}

absl::Status DistributedLearner::Impl::Init() {
  const proto::RunConfig& c = options.config;
  if (c.torch_threads() > 0) at::set_num_threads(c.torch_threads());
  rank = options.rendezvous.rank;
  world = options.rendezvous.world_size;
  if (world < 1 || rank < 0 || rank >= world) {
    return absl::InvalidArgumentError(
        absl::StrCat("rank ", rank, " is not in [0, world size ", world, ")"));
  }
  run_dir = rank == 0 ? c.logging().run_dir()
                      : absl::StrCat(c.logging().run_dir(), "/rank", rank);
  bool has_checkpoint = false;
  RETURN_IF_ERROR(InitRunDir(&has_checkpoint));
  if (c.device() == "cuda") {
    if (!torch::cuda::is_available()) {
      return absl::FailedPreconditionError(
          "device \"cuda\": this LibTorch has no CUDA or no GPU is visible "
          "(build against a CUDA LibTorch, see README \"CUDA\")");
    }
    const int local = options.rendezvous.local_rank;
    if (local >= static_cast<int>(torch::cuda::device_count())) {
      return absl::FailedPreconditionError(absl::StrCat(
          "local rank ", local, " has no GPU: ", torch::cuda::device_count(),
          " visible"));
    }
    device = torch::Device(torch::kCUDA, static_cast<int8_t>(local));
  }

  ASSIGN_OR_RETURN(nn::ModelShape shape, config::ModelShapeOf(c));
  torch::manual_seed(util::MixSeed(c.env().seed(), 0, kSeedWeights));
  net = nn::PolicyNet(shape);
  net->to(device);
  optimizer = std::make_unique<torch::optim::Adam>(
      net->parameters(), torch::optim::AdamOptions(c.ppo().learning_rate())
                             .eps(c.ppo().adam_eps()));
  if (c.ppo().value_norm()) {
    value_norm = std::make_unique<ValueNormalizer>(c.ppo().value_norm_beta());
  }
  state.model_fingerprint = config::ModelFingerprint(c);
  state.config_hash = config::ConfigHash(c);
  if (has_checkpoint) {
    ASSIGN_OR_RETURN(
        LoadedCheckpoint loaded,
        ReadLatestCheckpoint(run_dir + "/checkpoints", net, *optimizer,
                             state.model_fingerprint, files));
    for (const std::string& why : loaded.skipped) {
      Say(absl::StrCat("skipped a damaged checkpoint: ", why));
    }
    state = std::move(loaded.state);
    MoveOptimizerState(*optimizer, device);
    state.config_hash = config::ConfigHash(c);
    if (value_norm != nullptr) value_norm->set_moments(state.value_norm);
    last_checkpoint_update = state.update;
    Say(absl::StrCat("resuming from ", loaded.path, " (update ", state.update,
                     ")"));
  }
  if (state.run_id == 0 && rank == 0) {
    // A fresh run (or one from train_local's checkpoint): a new id that
    // actors of older runs cannot match by accident.
    std::random_device entropy;
    while (state.run_id == 0) {
      state.run_id = (uint64_t{entropy()} << 32) ^ entropy();
    }
  }
  if (rank == 0) {
    // This start's id (ranks > 0 take rank 0's, ShareStartState).
    std::random_device entropy;
    while (learner_start == 0) {
      learner_start = (uint64_t{entropy()} << 32) ^ entropy();
    }
  }
  version.store(state.update);
  start_update = state.update;

  ASSIGN_OR_RETURN(rl::BatchedEnvConfig env, config::BatchedEnvConfigOf(c));
  ASSIGN_OR_RETURN(rl::Spec made, rl::Spec::Create(env.env.map_size,
                                                   env.features, env.actions));
  spec.emplace(std::move(made));
  step_options = rl::GameStepOptions{env.decode, env.masks, env.curriculum};
  env_config = env.env;
  SegmentBatcher::Options batch_options;
  batch_options.dense_gamma = c.ppo().gamma();
  batch_options.dense_lambda = c.ppo().gae_lambda();
  batch_options.recompute_values = c.learner().recompute_values();
  batcher = std::make_unique<SegmentBatcher>(*spec, batch_options);
  storage = std::make_unique<RolloutStorage>(
      c.ppo().num_steps(), c.env().num_envs(), spec->num_planes(),
      spec->height(), spec->width(), c.ppo().gamma(), c.ppo().gae_lambda());
  rollout::NetPolicy::ValueTransform to_env_scale;
  if (value_norm != nullptr) {
    ValueNormalizer* norm = value_norm.get();
    to_env_scale = [norm](const torch::Tensor& v) {
      return norm->Denormalize(v);
    };
  }
  policy = std::make_unique<rollout::NetPolicy>(
      net, c.ppo().sum_all_components(), std::move(to_env_scale), "learner");

  // Sockets.
  const bool allow_public = c.cluster().allow_public_bind();
  ASSIGN_OR_RETURN(curve,
                   net::LoadCurveKeysIfSet(c.cluster().curve_keys_dir()));
  for (const std::string* e :
       {&c.cluster().segment_endpoint(), &c.cluster().parameter_endpoint(),
        &c.cluster().parameter_request_endpoint()}) {
    RETURN_IF_ERROR(net::CheckBindEndpoint(*e, allow_public, curve != nullptr));
  }
  net::SocketOptions pull_options;
  pull_options.curve = curve;
  pull_options.max_message_bytes = c.learner().max_segment_bytes();
  // A short receive queue: back-pressure reaches the actors soon.
  pull_options.receive_high_water_mark = 4;
  pull_options.receive_buffer_bytes = 4096;
  ASSIGN_OR_RETURN(
      net::Socket pull_socket,
      net::Socket::Create(context, zmq::socket_type::pull, pull_options));
  ASSIGN_OR_RETURN(const std::string segment_endpoint,
                   RankEndpoint(c.cluster().segment_endpoint(),
                                options.rendezvous.local_rank));
  ASSIGN_OR_RETURN(endpoints.segments, pull_socket.Bind(segment_endpoint));
  pull.emplace(std::move(pull_socket));
  endpoints.all_segments = {endpoints.segments};
  if (world > 1) {
    RETURN_IF_ERROR(ConnectRanks());
    RETURN_IF_ERROR(ShareStartState());
  }
  if (rank > 0) {
    RETURN_IF_ERROR(files->WriteFileAtomic(
        run_dir + "/learner.endpoints",
        absl::StrCat("segments=", endpoints.segments, "\nrank=", rank,
                     "\nrun_id=", Hex(state.run_id), "\n")));
    return FinishInit();
  }
  net::SocketOptions router_options;
  router_options.max_message_bytes = 4096;
  router_options.curve = curve;
  ASSIGN_OR_RETURN(
      net::Socket router_socket,
      net::Socket::Create(context, zmq::socket_type::router, router_options));
  ASSIGN_OR_RETURN(
      endpoints.parameter_requests,
      router_socket.Bind(c.cluster().parameter_request_endpoint()));
  router.emplace(std::move(router_socket));
  net::SocketOptions pub_options;
  pub_options.send_high_water_mark = 4;  // versions, not a history
  pub_options.curve = curve;
  ASSIGN_OR_RETURN(
      net::Socket pub_socket,
      net::Socket::Create(context, zmq::socket_type::pub, pub_options));
  ASSIGN_OR_RETURN(endpoints.parameters,
                   pub_socket.Bind(c.cluster().parameter_endpoint()));
  pub.emplace(std::move(pub_socket));

  league::ClientOptions league_options;
  league_options.endpoint = c.league().endpoint();
  league_options.timeout_ms = 3000;
  league_options.curve = curve;
  league_options.client_name = "learner";
  ASSIGN_OR_RETURN(league,
                   league::LeagueClient::Connect(context, league_options));

  RETURN_IF_ERROR(files->WriteFileAtomic(run_dir + "/config.textproto",
                                         config::ToTextConfig(c)));
  RETURN_IF_ERROR(files->WriteFileAtomic(
      run_dir + "/learner.endpoints",
      absl::StrCat("segments=", absl::StrJoin(endpoints.all_segments, ","),
                   "\nparameters=", endpoints.parameters,
                   "\nparameter_requests=", endpoints.parameter_requests,
                   "\nrun_id=", Hex(state.run_id), "\nworld_size=", world,
                   "\n")));
  return FinishInit();
}

absl::Status DistributedLearner::Impl::FinishInit() {
  const proto::RunConfig& c = options.config;
  std::vector<std::string> columns;
  if (rank == 0) eval_anchors = config::EvaluationAnchors(c);
  LearnerLog header;
  FillEvaluation(header);
  for (auto& [name, value] : Metrics(header)) columns.push_back(name);
  metrics::MetricsLogOptions log_options;
  log_options.csv_path = run_dir + "/metrics.csv";
  log_options.columns = std::move(columns);
  log_options.append = options.resume;
  if (c.logging().tensorboard()) log_options.tensorboard_dir = run_dir + "/tb";
  log_options.files = files;
  std::string note;
  ASSIGN_OR_RETURN(metrics_log, metrics::MetricsLog::Open(log_options, &note));
  if (!note.empty()) Say(note);

  // The league: this update's snapshot (adopted when a crash came after
  // registering it), the first opponent of a fresh run.
  if (rank == 0 && state.update % c.self_play().snapshot_every_updates() == 0) {
    if (absl::Status s = AdoptSnapshot(); !s.ok()) {
      Say(absl::StrCat("league not reachable yet (", s.message(),
                       "); the snapshot is registered when it is"));
      snapshot_pending = true;
    } else {
      RefreshLeagueRatings();
    }
  }
  if (rank == 0 && !eval_anchors.empty()) {
    if (absl::Status s = EnsureAnchors(); !s.ok()) {
      Say(absl::StrCat("evaluation anchors not registered yet (", s.message(),
                       "); retried after each update"));
      anchors_pending = true;
    }
  }
  if (rank == 0) RETURN_IF_ERROR(Publish());
  if (collectives != nullptr) {
    watchdog_running = true;
    collectives->StartWatchdog(
        /*interval_seconds=*/1.0, c.learner().peer_timeout_seconds(),
        [this](Collectives::WatchdogEvent event, const std::string& why) {
          if (event == Collectives::WatchdogEvent::kStopRequested) {
            peer_stop.store(true);
            return;
          }
          {
            std::lock_guard<std::mutex> lock(mu);
            peer_lost_message = why;
          }
          peer_lost.store(true);
          queue_cv.notify_all();
        });
  }
  intake = std::thread([this] { IntakeLoop(); });
  last_update_end = util::MonotonicSeconds();
  if (rank == 0) {
    Say(absl::StrCat("run ", Hex(state.run_id), " update ", state.update,
                     world > 1 ? absl::StrCat(" on ", world, " ranks") : "",
                     "; segments ", absl::StrJoin(endpoints.all_segments, ","),
                     ", parameters ", endpoints.parameters, ", requests ",
                     endpoints.parameter_requests, ", league ",
                     c.league().endpoint()));
  } else {
    Say(absl::StrCat("run ", Hex(state.run_id), " update ", state.update,
                     "; segments ", endpoints.segments));
  }
  return absl::OkStatus();
}

absl::Status DistributedLearner::Impl::ConnectRanks() {
  const proto::RunConfig& c = options.config;
  const config::Rendezvous& rv = options.rendezvous;
  const std::string rendezvous_file =
      c.logging().run_dir() + "/learner.rendezvous";
  absl::Status file_status;
  const int timeout_ms = static_cast<int>(
      std::min(1e9, 1000 * c.learner().collective_timeout_seconds()));
  Say(absl::StrCat("joining ", world, " ranks at ", rv.master_addr, ":",
                   rv.master_port == 0 ? std::string("(any port)")
                                       : absl::StrCat(rv.master_port),
                   " (", rv.source, ")"));
  absl::StatusOr<std::unique_ptr<Collectives>> connected =
      Collectives::Connect(rv, timeout_ms, [&](int port) {
        file_status = files->WriteFileAtomic(
            rendezvous_file, absl::StrCat("master_addr=", rv.master_addr,
                                          "\nmaster_port=", port, "\n"));
      });
  RETURN_IF_ERROR(file_status);
  if (!connected.ok()) return connected.status();
  collectives = *std::move(connected);
  return absl::OkStatus();
}

// Rank 0's state (weights, optimizer, counters, run id: fresh or resumed)
// goes to every rank through the store, as a checkpoint in memory, so ranks
// need no shared file system; the ranks' configs must agree; the segment
// endpoints come back to rank 0.
absl::Status DistributedLearner::Impl::ShareStartState() {
  const proto::RunConfig& c = options.config;
  const std::string training_config = TrainingConfigText(c);
  if (rank == 0) {
    if (value_norm != nullptr) state.value_norm = value_norm->moments();
    ASSIGN_OR_RETURN(std::string bytes,
                     EncodeCheckpointBytes(net, *optimizer, state));
    RETURN_IF_ERROR(collectives->SetShared("config", training_config));
    RETURN_IF_ERROR(collectives->SetShared("state", bytes));
    RETURN_IF_ERROR(
        collectives->SetShared("learner_start", absl::StrCat(learner_start)));
    for (int r = 1; r < world; ++r) {
      ASSIGN_OR_RETURN(std::string endpoint,
                       collectives->GetShared(absl::StrCat("segments/", r)));
      endpoints.all_segments.push_back(std::move(endpoint));
    }
  } else {
    RETURN_IF_ERROR(collectives->SetShared(absl::StrCat("segments/", rank),
                                           endpoints.segments));
    ASSIGN_OR_RETURN(std::string rank0_config,
                     collectives->GetShared("config"));
    if (rank0_config != training_config) {
      return absl::FailedPreconditionError(absl::StrCat(
          "rank ", rank,
          "'s run config differs from rank 0's (only cluster, "
          "logging and league may differ); rank 0 has:\n",
          rank0_config, "\nrank ", rank, " has:\n", training_config));
    }
    ASSIGN_OR_RETURN(std::string bytes, collectives->GetShared("state"));
    const std::string config_hash = state.config_hash;
    ASSIGN_OR_RETURN(state, DecodeCheckpointBytes(bytes, net, *optimizer,
                                                  state.model_fingerprint));
    MoveOptimizerState(*optimizer, device);
    state.config_hash = config_hash;
    if (value_norm != nullptr) value_norm->set_moments(state.value_norm);
    version.store(state.update);
    start_update = state.update;
    ASSIGN_OR_RETURN(std::string start,
                     collectives->GetShared("learner_start"));
    if (!absl::SimpleAtoi(start, &learner_start)) {
      return absl::InternalError(
          absl::StrCat("rank 0's learner_start \"", start, "\" is no number"));
    }
  }
  return CheckReplicas(/*report=*/true);
}

// Every rank's checksum; an error naming the ranks that differ from rank 0.
absl::Status DistributedLearner::Impl::CheckReplicas(bool report) {
  const uint64_t mine = ReplicaChecksum(net, value_norm.get());
  absl::StatusOr<std::vector<int64_t>> all =
      collectives->AllGather(static_cast<int64_t>(mine));
  if (!all.ok()) return PeerFailure(all.status());
  std::vector<std::string> differ;
  for (int r = 1; r < world; ++r) {
    if ((*all)[r] != (*all)[0]) {
      differ.push_back(
          absl::StrCat("rank ", r, " ", Hex(static_cast<uint64_t>((*all)[r]))));
    }
  }
  if (!differ.empty()) {
    return absl::InternalError(absl::StrCat(
        "the ranks' weights differ at update ", state.update, ": rank 0 ",
        Hex(static_cast<uint64_t>((*all)[0])), ", ",
        absl::StrJoin(differ, ", "),
        " (nondeterministic kernels, different LibTorch builds or thread "
        "counts?)"));
  }
  if (report && rank == 0) {
    Say(absl::StrCat("weights agree on ", world, " ranks at update ",
                     state.update, " (checksum ", Hex(mine), ")"));
  }
  return absl::OkStatus();
}

// A failed collective: the watchdog usually knows who is gone (a dead
// peer's connections close at once, its heartbeat stops a little later).
absl::Status DistributedLearner::Impl::PeerFailure(const absl::Status& status) {
  if (!watchdog_running) return status;  // at start-up: nobody to ask
  const double until =
      // The verdict comes within the timeout plus two heartbeat intervals;
      // a loaded machine gets a margin.
      util::MonotonicSeconds() +
      options.config.learner().peer_timeout_seconds() + 10;
  std::unique_lock<std::mutex> lock(mu);
  while (!peer_lost.load() && util::MonotonicSeconds() < until) {
    queue_cv.wait_for(lock, std::chrono::milliseconds(200));
  }
  if (peer_lost.load()) {
    return absl::UnavailableError(
        absl::StrCat(peer_lost_message, "; ", status.message()));
  }
  return status;
}

void DistributedLearner::Impl::IntakeLoop() {
  const size_t capacity =
      static_cast<size_t>(options.config.learner().queue_segments());
  while (!stop_intake.load()) {
    bool room;
    {
      std::lock_guard<std::mutex> lock(mu);
      room = queue.size() < capacity;
    }
    // Rank 0 alone answers parameter requests.
    std::vector<net::Socket*> sockets;
    if (router.has_value()) sockets.push_back(&*router);
    const size_t pull_index = sockets.size();
    if (room) sockets.push_back(&*pull);
    absl::StatusOr<std::vector<bool>> readable =
        net::PollReadable(sockets, 100);
    if (!readable.ok()) {
      Say(absl::StrCat("intake poll failed: ", readable.status().message()));
      return;
    }
    if (router.has_value() && (*readable)[0]) {
      for (int i = 0; i < 64; ++i) {
        absl::StatusOr<net::Frames> frames = router->Receive(0);
        if (!frames.ok()) break;
        HandleRequest(*frames);
      }
    }
    if (room && (*readable)[pull_index]) {
      for (int i = 0; i < 16; ++i) {
        {
          std::lock_guard<std::mutex> lock(mu);
          if (queue.size() >= capacity) break;
        }
        absl::StatusOr<net::Frames> frames = pull->Receive(0);
        if (!frames.ok()) break;
        HandleSegment(*frames);
      }
    }
  }
}

void DistributedLearner::Impl::HandleSegment(const net::Frames& frames) {
  {
    std::lock_guard<std::mutex> lock(mu);
    ++counters.received;
  }
  if (frames.size() != 1) return Drop("malformed");
  Incoming in;
  in.bytes = frames[0].size();
  if (!in.segment.ParseFromArray(frames[0].data(),
                                 static_cast<int>(frames[0].size()))) {
    return Drop("unparsable");
  }
  const proto::Segment& s = in.segment;
  if (s.protocol_version() != trajectory::kTrajectoryProtocolVersion) {
    return Drop("protocol_version");
  }
  if (s.run_id() != state.run_id) return Drop("run_id");
  SeeActor(s.actor_id());
  if (s.model_fingerprint() != state.model_fingerprint) {
    return Drop("fingerprint");
  }
  if (s.has_evaluation()) return HandleEvaluation(s);
  // Played by an earlier start of the learner with a version this one did
  // not resume with: those weights are lost, the segment is off-policy for
  // whatever this start calls that version.
  if (s.learner_start() != learner_start && s.policy_version() > start_update) {
    return Drop("lost_version");
  }
  const int64_t current = version.load();
  if (s.policy_version() > current) return Drop("future_version");
  if (current - s.policy_version() >
      options.config.learner().max_policy_lag()) {
    return Drop("policy_lag");
  }
  {
    std::lock_guard<std::mutex> lock(mu);
    queue.push_back(std::move(in));
  }
  queue_cv.notify_one();
}

void DistributedLearner::Impl::HandleEvaluation(const proto::Segment& s) {
  const proto::EvaluationGame& e = s.evaluation();
  const int every = options.config.evaluation().every_updates();
  const bool known = std::find(eval_anchors.begin(), eval_anchors.end(),
                               e.anchor()) != eval_anchors.end();
  if (!known || every <= 0 || s.num_steps() != 0 || e.winner() < -1 ||
      e.winner() > 1 || (s.learner_sides() != 1 && s.learner_sides() != 2) ||
      s.policy_version() < 0 || s.policy_version() > version.load()) {
    return Drop("malformed");
  }
  const int learner = s.learner_sides() == 1 ? 0 : 1;
  std::lock_guard<std::mutex> lock(mu);
  ++counters.evaluation_games;
  EvalRound& round = eval_rounds[s.policy_version() / every];
  ++round.games;
  round.min_version = std::min(round.min_version, s.policy_version());
  round.max_version = std::max(round.max_version, s.policy_version());
  EvalTally& t = round.tallies[e.anchor()];
  ++t.games;
  if (e.winner() == learner) ++t.wins;
  if (e.winner() == -1) ++t.draws;
  while (eval_rounds.size() > 8) eval_rounds.erase(eval_rounds.begin());
}

void DistributedLearner::Impl::FillEvaluation(LearnerLog& log) {
  if (eval_anchors.empty()) return;
  for (const std::string& a : eval_anchors) log.eval.push_back({a});
  std::lock_guard<std::mutex> lock(mu);
  if (eval_rounds.empty()) return;
  // The newest round that has as many games as the one before it (or the
  // oldest kept): a round that just began would show its first game only,
  // while the round before it is complete.
  auto shown = eval_rounds.rbegin();
  for (auto it = eval_rounds.rbegin(); it != eval_rounds.rend(); ++it) {
    shown = it;
    auto older = std::next(it);
    if (older == eval_rounds.rend() ||
        it->second.games >= older->second.games) {
      break;
    }
  }
  const EvalRound& round = shown->second;
  const std::map<std::string, EvalTally>& tallies = round.tallies;
  log.eval_version = static_cast<double>(round.min_version);
  for (LearnerLog::Eval& e : log.eval) {
    auto it = tallies.find(e.anchor);
    if (it == tallies.end()) continue;
    const EvalTally& t = it->second;
    const double score = t.wins + 0.5 * t.draws;
    const agents::Interval ci =
        agents::WilsonInterval(score, static_cast<double>(t.games));
    e.games = t.games;
    e.win_rate = score / static_cast<double>(t.games);
    e.low = ci.low;
    e.high = ci.high;
  }
}

void DistributedLearner::Impl::HandleRequest(net::Frames& frames) {
  // [identity, empty, request] from a DEALER.
  if (frames.size() != 3 || frames[1].size() != 0) {
    std::lock_guard<std::mutex> lock(mu);
    ++counters.bad_requests;
    return;
  }
  proto::ParametersRequest request;
  const bool valid =
      request.ParseFromArray(frames[2].data(),
                             static_cast<int>(frames[2].size())) &&
      request.protocol_version() == trajectory::kTrajectoryProtocolVersion;
  if (!valid) {
    std::lock_guard<std::mutex> lock(mu);
    ++counters.bad_requests;
    // Still answered, so that the client does not wait for nothing.
  }
  std::shared_ptr<const std::vector<std::string>> current;
  {
    std::lock_guard<std::mutex> lock(mu);
    ++counters.parameter_requests;
    if (valid) actor_seen[request.actor_id()] = util::MonotonicSeconds();
    // A heartbeat of an actor that holds the current version: an empty
    // reply says the learner is there without sending the weights again.
    const bool current_held = valid &&
                              request.have_version() == published_version &&
                              request.have_learner_start() == learner_start;
    if (!current_held) current = parameter_frames;
  }
  net::Frames reply;
  reply.push_back(std::move(frames[0]));
  reply.emplace_back();
  if (current != nullptr) {
    for (const std::string& f : *current)
      reply.emplace_back(f.data(), f.size());
  }
  router->Send(reply, 0).IgnoreError();  // a peer that left is not an error
}

absl::Status DistributedLearner::Impl::Publish() {
  trajectory::ParameterInfo info;
  info.run_id = state.run_id;
  info.version = state.update;
  info.model_fingerprint = state.model_fingerprint;
  if (value_norm != nullptr) {
    info.value_norm_mean = value_norm->mean();
    info.value_norm_std = value_norm->std();
  }
  info.env_steps = state.env_steps;
  info.learner_entry_id = state.latest_snapshot_id;
  info.eval_every_updates = options.config.evaluation().every_updates();
  info.learner_start = learner_start;
  auto frames = std::make_shared<const std::vector<std::string>>(
      trajectory::EncodeParameters(
          info, nn::SerializeWeights(net),
          options.config.learner().parameter_chunk_bytes()));
  {
    std::lock_guard<std::mutex> lock(mu);
    parameter_frames = frames;
    published_version = info.version;
  }
  version.store(state.update);
  net::Frames message = FramesOf(*frames);
  // PUB never blocks: a subscriber that is behind loses versions, not the
  // learner's time; it asks on the request socket when it needs one.
  return pub->Send(message, 0);
}

absl::Status DistributedLearner::Impl::RegisterSnapshot() {
  league::CheckpointInfo info;
  info.player_id = std::string(kLearnerPlayerId);
  info.policy_version = state.update;
  info.env_steps = state.env_steps;
  info.config_hash = state.config_hash;
  ASSIGN_OR_RETURN(proto::EntryMsg entry,
                   league->Register(info, nn::SerializeWeights(net)));
  state.latest_snapshot_id = entry.id();
  ++state.snapshots;
  snapshot_pending = false;
  return absl::OkStatus();
}

void DistributedLearner::Impl::RefreshLeagueRatings() {
  absl::StatusOr<std::vector<proto::LeaderboardRow>> rows =
      league->Leaderboard(0);
  if (!rows.ok()) return;
  league_pool_size = static_cast<double>(rows->size());
  league_top_expose = kNaN;
  league_learner_expose = kNaN;
  int64_t newest_rated = -1;
  for (const proto::LeaderboardRow& row : *rows) {  // by expose, descending
    const proto::EntryMsg& e = row.entry();
    if (e.anchor()) continue;
    if (std::isnan(league_top_expose)) league_top_expose = e.expose();
    // A snapshot just registered has played nothing (its expose is 0 by
    // construction): the newest one with games says how the learner rates.
    if (e.player_id() == kLearnerPlayerId && e.games() > 0 &&
        e.id() > newest_rated) {
      newest_rated = e.id();
      league_learner_expose = e.expose();
    }
  }
}

// A resumed run may find its own update's snapshot (registered after the
// checkpoint was written) or entries of later updates (checkpoints lost):
// the first is adopted, the others reported.
absl::Status DistributedLearner::Impl::AdoptSnapshot() {
  ASSIGN_OR_RETURN(std::vector<proto::EntryMsg> pool, league->ListPool());
  std::optional<int64_t> own;
  for (const proto::EntryMsg& e : pool) {
    if (e.anchor() || e.player_id() != kLearnerPlayerId) continue;
    if (e.policy_version() == state.update &&
        e.config_hash() == state.config_hash) {
      own = e.id();
    } else if (e.policy_version() > state.update && options.resume) {
      Say(absl::StrCat("league entry ", e.id(), " is a snapshot of update ",
                       e.policy_version(), ", newer than this checkpoint's ",
                       state.update, "; it stays in the pool"));
    }
  }
  if (own.has_value() && options.resume) {
    if (*own != state.latest_snapshot_id) {
      state.latest_snapshot_id = *own;
      ++state.snapshots;
    }
    snapshot_pending = false;
    return absl::OkStatus();
  }
  return RegisterSnapshot();
}

absl::Status DistributedLearner::Impl::EnsureAnchors() {
  ASSIGN_OR_RETURN(std::vector<proto::EntryMsg> pool, league->ListPool());
  for (const std::string& name : eval_anchors) {
    const std::string player = league::ScriptedAnchorPlayerId(name);
    const bool present =
        std::any_of(pool.begin(), pool.end(), [&](const proto::EntryMsg& e) {
          return e.anchor() && e.player_id() == player;
        });
    if (present) continue;
    league::CheckpointInfo info;
    info.player_id = player;
    info.config_hash = "scripted";
    ASSIGN_OR_RETURN(
        proto::EntryMsg entry,
        league->AddAnchor(info, "", league::ScriptedAnchorRating(name)));
    Say(absl::StrFormat("league anchor %d: %s (mu %.0f)", entry.id(), player,
                        entry.rating().mu()));
  }
  anchors_pending = false;
  return absl::OkStatus();
}

absl::Status DistributedLearner::Impl::SaveCheckpoint() {
  if (value_norm != nullptr) state.value_norm = value_norm->moments();
  RETURN_IF_ERROR(WriteCheckpoint(run_dir + "/checkpoints", net, *optimizer,
                                  state, /*keep=*/3, files));
  last_checkpoint_update = state.update;
  return absl::OkStatus();
}

absl::Status DistributedLearner::Impl::Update(const std::atomic<bool>& stop) {
  const proto::RunConfig& c = options.config;
  const int64_t need = storage->num_steps() * storage->num_envs();
  LearnerLog log;
  std::vector<int64_t> lags;
  // Sums over this rank's finished games (averaged over all ranks below).
  double episodes = 0, return_sum = 0, returns_n = 0, length_sum = 0,
         win_sum = 0, ice_sum = 0, ice_n = 0, water_sum = 0, water_n = 0;
  int64_t segments = 0, segment_bytes = 0, segment_steps = 0;
  double wait = 0, replay = 0;
  trajectory::ReplayExpectations expect;
  expect.run_id = state.run_id;
  expect.model_fingerprint = state.model_fingerprint;
  expect.max_steps = c.actor().segment_steps();

  bool want_stop = false;
  while (true) {
    if (peer_lost.load()) {
      std::lock_guard<std::mutex> lock(mu);
      return absl::UnavailableError(peer_lost_message);
    }
    if (stop.load() || peer_stop.load() ||
        util::MonotonicSeconds() >= deadline) {
      want_stop = true;
      break;
    }
    if (batcher->pending_steps() >= need) break;
    std::optional<Incoming> in;
    {
      const double t0 = util::MonotonicSeconds();
      std::unique_lock<std::mutex> lock(mu);
      queue_cv.wait_for(lock, std::chrono::milliseconds(200),
                        [&] { return !queue.empty() || peer_lost.load(); });
      if (!queue.empty()) {
        in = std::move(queue.front());
        queue.pop_front();
      }
      wait += util::MonotonicSeconds() - t0;
    }
    if (!in.has_value()) continue;
    const proto::Segment& s = in->segment;
    const int64_t lag = state.update - s.policy_version();
    if (lag > c.learner().max_policy_lag()) {
      Drop("policy_lag");
      continue;
    }
    const double r0 = util::MonotonicSeconds();
    trajectory::RejectReason reason = trajectory::RejectReason::kNone;
    absl::StatusOr<trajectory::ReplayedSegment> replayed =
        trajectory::ReplaySegment(s, *spec, step_options, env_config, expect,
                                  &reason);
    replay += util::MonotonicSeconds() - r0;
    if (!replayed.ok()) {
      Drop(ReasonOf(reason));
      continue;
    }
    ++segments;
    segment_bytes += static_cast<int64_t>(in->bytes);
    segment_steps += int64_t{replayed->num_steps} * replayed->sides;
    lags.push_back(lag);
    log.actors.insert(s.actor_id());
    for (const trajectory::ReplayedStep& step : replayed->steps) {
      returns[{s.actor_id(), s.game_id(), step.player}] += step.reward;
    }
    if (s.has_end()) {
      for (int p = 0; p < 2; ++p) {
        if ((s.learner_sides() & (1u << p)) == 0) continue;
        auto it = returns.find({s.actor_id(), s.game_id(), p});
        if (s.end().has_learner_return() &&
            __builtin_popcount(s.learner_sides()) == 1) {
          // The actor's sum over the whole game: this rank may have seen
          // only some of its segments (the others went to other ranks).
          return_sum += s.end().learner_return();
          ++returns_n;
        } else if (it != returns.end()) {
          // Older actors: the replayed sum (partial when segments were
          // dropped).
          return_sum += it->second;
          ++returns_n;
        }
        if (it != returns.end()) returns.erase(it);
        ++episodes;
        length_sum += s.end().length();
        win_sum += s.end().winner() == p    ? 1.0
                   : s.end().winner() == -1 ? 0.5
                                            : 0.0;
        if (s.end().ice_dug_size() == 2) {
          ice_sum += s.end().ice_dug(p);
          ++ice_n;
        }
        if (s.end().water_made_size() == 2) {
          water_sum += s.end().water_made(p);
          ++water_n;
        }
      }
    }
    // Games whose last segment never comes here (an actor died, or it went
    // to another rank) must not grow the map without bound.
    while (returns.size() > 100000) returns.erase(returns.begin());
    {
      std::lock_guard<std::mutex> lock(mu);
      ++counters.accepted;
    }
    batcher->Add(*std::move(replayed));
  }
  if (collectives != nullptr) {
    // All ranks stop at the same update: a rank that wants to stop tells the
    // others' waits (through the store) and every rank votes here.
    if (want_stop && !peer_stop.load()) collectives->RequestStop();
    absl::StatusOr<std::vector<int64_t>> votes =
        collectives->AllGather(want_stop ? 1 : 0);
    if (!votes.ok()) return PeerFailure(votes.status());
    want_stop = std::find(votes->begin(), votes->end(), 1) != votes->end();
  }
  if (want_stop) return absl::CancelledError("stopped");

  const double u0 = util::MonotonicSeconds();
  const auto value_of = [this](const torch::Tensor& obs) {
    rollout::PlayerBatch b;
    b.obs = obs.to(device);
    return policy->Value(b).to(torch::kCPU);
  };
  ASSIGN_OR_RETURN(torch::Tensor next_value, batcher->Fill(*storage, value_of));
  state.env_steps += need * world;
  log.learning_rate = AnnealedLearningRate(c.ppo(), state.env_steps);
  at::Generator generator =
      at::make_generator<at::CPUGeneratorImpl>(util::MixSeed(
          c.env().seed(), static_cast<uint64_t>(state.update), kSeedShuffle));
  absl::StatusOr<UpdateStats> learned = LearnFromStorage(
      net, *optimizer, *storage, next_value, c.ppo(), log.learning_rate,
      generator, value_norm.get(), collectives.get());
  if (!learned.ok()) {
    if (collectives != nullptr && absl::IsUnavailable(learned.status())) {
      replicas_consistent = false;
      return PeerFailure(learned.status());
    }
    return learned.status();
  }
  log.ppo = *learned;
  // The figures of all ranks' games (identical on every rank, so the
  // counters in the checkpoint are too).
  std::vector<double> sums = {episodes,
                              return_sum,
                              returns_n,
                              length_sum,
                              win_sum,
                              ice_sum,
                              ice_n,
                              water_sum,
                              water_n,
                              static_cast<double>(segments),
                              static_cast<double>(segment_bytes),
                              static_cast<double>(segment_steps)};
  if (collectives != nullptr) {
    std::vector<torch::Tensor> t = {
        torch::tensor(sums, torch::TensorOptions(torch::kDouble))};
    if (absl::Status s = collectives->AllReduceMean(t); !s.ok()) {
      replicas_consistent = false;  // updated weights, counters not yet
      return PeerFailure(s);
    }
    for (size_t i = 0; i < sums.size(); ++i) {
      sums[i] = t[0][static_cast<int64_t>(i)].item<double>() * world;
    }
  }
  const auto ratio = [](double sum, double n) {
    return n > 0 ? sum / n : std::numeric_limits<double>::quiet_NaN();
  };
  const int64_t all_episodes = std::llround(sums[0]);
  if (value_norm != nullptr) state.value_norm = value_norm->moments();
  ++state.update;
  state.episodes += all_episodes;
  if (collectives != nullptr) {
    const int every = c.learner().weight_check_every_updates();
    if (every > 0 && state.update % every == 0) {
      RETURN_IF_ERROR(CheckReplicas(/*report=*/true));
    }
  }
  const bool snapshot =
      rank == 0 && state.update % c.self_play().snapshot_every_updates() == 0;
  if (snapshot) {
    RETURN_IF_ERROR(SaveCheckpoint());
    snapshot_pending = true;
  }
  if (snapshot_pending) {
    if (absl::Status s = RegisterSnapshot(); !s.ok()) {
      Say(absl::StrCat(
          "snapshot of update ", state.update,
          " not registered, retrying after the next update: ", s.message()));
    } else {
      // The league answered just now: one more request (at most its
      // timeout if it died in between) for the figures of metrics.csv.
      RefreshLeagueRatings();
    }
  }
  if (anchors_pending) EnsureAnchors().IgnoreError();  // said at start-up
  if (rank == 0) {
    RETURN_IF_ERROR(Publish());
  } else {
    version.store(state.update);
  }
  if (rank == 0 && !snapshot &&
      state.update % c.logging().checkpoint_every_updates() == 0) {
    RETURN_IF_ERROR(SaveCheckpoint());
  }
  const double end = util::MonotonicSeconds();
  log.update_seconds = end - u0;

  log.update = state.update;
  log.env_steps = state.env_steps;
  const double wall = std::max(1e-9, end - last_update_end);
  last_update_end = end;
  log.sps = static_cast<double>(need * world) / wall;
  log.segments_per_s = sums[9] / wall;
  log.bytes_per_step = ratio(sums[10], sums[11]);
  log.lag_p50 = Percentile(lags, 0.5);
  log.lag_p95 = Percentile(lags, 0.95);
  log.lag_max =
      lags.empty()
          ? std::numeric_limits<double>::quiet_NaN()
          : static_cast<double>(*std::max_element(lags.begin(), lags.end()));
  {
    std::lock_guard<std::mutex> lock(mu);
    log.queue_depth = static_cast<int64_t>(queue.size());
    log.dropped = counters.dropped;
    const double now = util::MonotonicSeconds();
    for (const auto& [id, seen] : actor_seen) {
      if (now - seen <= c.learner().actor_live_seconds()) ++log.actors_live;
    }
    log.actors_known = static_cast<int64_t>(actor_seen.size());
  }
  log.episodes = all_episodes;
  log.episode_return = ratio(sums[1], sums[2]);
  log.episode_length = ratio(sums[3], sums[0]);
  log.win_rate = ratio(sums[4], sums[0]);
  log.ice_dug = ratio(sums[5], sums[6]);
  log.water_made = ratio(sums[7], sums[8]);
  if (value_norm != nullptr) {
    log.value_norm_mean = value_norm->mean();
    log.value_norm_std = value_norm->std();
  }
  log.learner_entry = state.latest_snapshot_id;
  log.league_pool_size = league_pool_size;
  log.league_top_expose = league_top_expose;
  log.league_learner_expose = league_learner_expose;
  log.wait_seconds = wait;
  log.replay_seconds = replay;
  log.replay_us_per_step =
      segment_steps > 0 ? 1e6 * replay / static_cast<double>(segment_steps) : 0;
  FillEvaluation(log);
  WriteLog(log);
  std::vector<double> values;
  for (auto& [name, value] : Metrics(log)) values.push_back(value);
  std::string warning;
  RETURN_IF_ERROR(metrics_log->Append(values, &warning));
  if (!warning.empty()) Say(warning);
  return absl::OkStatus();
}

void DistributedLearner::Impl::WriteLog(const LearnerLog& l) {
  if (options.console == nullptr ||
      l.update % options.config.logging().log_every_updates() != 0) {
    return;
  }
  int64_t dropped = 0;
  for (auto& [reason, n] : l.dropped) dropped += n;
  std::string actors;
  for (uint64_t a : l.actors)
    absl::StrAppend(&actors, actors.empty() ? "" : ",", a);
  if (rank > 0) *options.console << "learner rank " << rank << ": ";
  *options.console << absl::StrFormat(
      "update %4d | steps %8d | %5.0f sps | seg/s %5.1f %4.0f B/step | lag "
      "p50 %.0f p95 %.0f max %.0f | queue %2d drop %d | episodes %2d ret "
      "%6.2f len %5.1f win %.2f ice %5.0f water %4.0f | pi %+.4f v %.4f ent "
      "%6.2f kl %.4f clip %.3f ev %+.2f | wait %.1fs replay %.1fs update "
      "%.1fs | actors live %d/%d | from actors %s%s\n",
      l.update, l.env_steps, l.sps, l.segments_per_s, l.bytes_per_step,
      l.lag_p50, l.lag_p95, l.lag_max, l.queue_depth, dropped, l.episodes,
      l.episode_return, l.episode_length, l.win_rate, l.ice_dug, l.water_made,
      l.ppo.policy_loss, l.ppo.value_loss, l.ppo.entropy, l.ppo.approx_kl,
      l.ppo.clip_fraction, l.ppo.explained_variance, l.wait_seconds,
      l.replay_seconds, l.update_seconds, l.actors_live, l.actors_known, actors,
      EvalText(l));
  options.console->flush();
}

DistributedLearner::DistributedLearner(std::unique_ptr<Impl> impl)
    : impl_(std::move(impl)) {}

DistributedLearner::~DistributedLearner() {
  // First: its callback uses members declared after `collectives`.
  if (impl_->collectives != nullptr) impl_->collectives->StopWatchdog();
  impl_->stop_intake.store(true);
  if (impl_->intake.joinable()) impl_->intake.join();
}

absl::StatusOr<std::unique_ptr<DistributedLearner>> DistributedLearner::Create(
    const DistributedLearnerOptions& options) {
  RETURN_IF_ERROR(config::ValidateRunConfig(options.config));
  auto impl = std::make_unique<Impl>();
  impl->options = options;
  impl->files = options.file_system != nullptr ? options.file_system
                                               : util::PosixFileSystem();
  RETURN_IF_ERROR(impl->Init());
  return std::unique_ptr<DistributedLearner>(
      new DistributedLearner(std::move(impl)));
}

absl::Status DistributedLearner::RunUpdates(int n) {
  for (int i = 0; i < n; ++i) RETURN_IF_ERROR(impl_->Update(stop_));
  return absl::OkStatus();
}

absl::Status DistributedLearner::Run() {
  Impl& m = *impl_;
  const proto::RunConfig& c = m.options.config;
  // The time limit is a stop request like a signal (ranks agree on it in
  // Update); the counters are equal on all ranks, so they need no vote.
  if (c.max_minutes() > 0) {
    m.deadline = util::MonotonicSeconds() + 60 * c.max_minutes();
  }
  absl::Status status;
  while (true) {
    const TrainerState& s = m.state;
    if (c.max_updates() > 0 && s.update >= c.max_updates()) break;
    if (c.total_env_steps() > 0 && s.env_steps >= c.total_env_steps()) break;
    status = m.Update(stop_);
    if (absl::IsCancelled(status)) {
      status = absl::OkStatus();
      break;
    }
    if (!status.ok()) break;
  }
  if (m.collectives != nullptr) m.collectives->StopWatchdog();
  // After a failed collective the weights may be half-way through an update:
  // the last checkpoint stays the one to resume from.
  if (m.rank == 0 && m.replicas_consistent &&
      m.last_checkpoint_update != m.state.update) {
    absl::Status saved = m.SaveCheckpoint();
    if (status.ok()) status = saved;
  }
  m.Say(absl::StrCat("stopped at update ", m.state.update,
                     status.ok() ? "" : absl::StrCat(": ", status.message())));
  if (m.options.console != nullptr && m.replicas_consistent) {
    *m.options.console << "learner: rank " << m.rank
                       << " final weights checksum "
                       << Hex(ReplicaChecksum(m.net, m.value_norm.get()))
                       << " at update " << m.state.update << "\n";
    m.options.console->flush();
  }
  return status;
}

const LearnerEndpoints& DistributedLearner::endpoints() const {
  return impl_->endpoints;
}
uint64_t DistributedLearner::run_id() const { return impl_->state.run_id; }
uint64_t DistributedLearner::learner_start() const {
  return impl_->learner_start;
}
const TrainerState& DistributedLearner::state() const { return impl_->state; }
IntakeCounters DistributedLearner::counters() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  IntakeCounters c = impl_->counters;
  c.queued = static_cast<int64_t>(impl_->queue.size());
  return c;
}
nn::PolicyNet& DistributedLearner::net() { return impl_->net; }

}  // namespace luxrl::learner
