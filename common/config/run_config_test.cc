#include "common/config/run_config.h"

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "common/config/text_config.h"
#include "common/nn/model_shape.h"
#include "common/rl/spec.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/config.pb.h"

namespace luxrl::config {
namespace {

using ::luxrl::IsOk;
using ::luxrl::StatusIs;
using ::testing::AllOf;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::MatchesRegex;
using ::testing::Not;

constexpr absl::StatusCode kInvalid = absl::StatusCode::kInvalidArgument;

// The repository root, from this file's path (CMake compiles sources by
// absolute path).
std::string RepoRoot() {
  const std::string file = __FILE__;  // <root>/common/config/<this file>
  const size_t at = file.rfind("/common/config/");
  return at == std::string::npos ? "." : file.substr(0, at);
}

std::string ConfigPath(const std::string& name) {
  return RepoRoot() + "/deploy/configs/" + name;
}

// A temporary file holding `text`, removed at the end of the test.
class TempFile {
 public:
  explicit TempFile(const std::string& text) {
    char name[] = "/tmp/run_config_test_XXXXXX";
    const int fd = mkstemp(name);
    EXPECT_GE(fd, 0);
    close(fd);
    path_ = name;
    std::ofstream(path_) << text;
  }
  ~TempFile() { std::remove(path_.c_str()); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

absl::Status Override(proto::RunConfig& config, const std::string& text) {
  return config::ApplyOverride(text, config);
}

// ---------------------------------------------------------------------------
// Defaults and the deploy configs.
// ---------------------------------------------------------------------------

TEST(RunConfigDefaults, EmptyConfigIsThePapersRunWithTheSmallModel) {
  const proto::RunConfig c;
  EXPECT_EQ(c.env().num_envs(), 8);
  EXPECT_EQ(c.env().num_threads(), 1);
  EXPECT_EQ(c.env().placement(), "published");
  EXPECT_TRUE(c.env().skip_unchanged_queue());
  EXPECT_EQ(c.model().preset(), "small");
  EXPECT_EQ(c.reward().dense_until_env_steps(), 100000000);
  EXPECT_DOUBLE_EQ(c.reward().ice_dug(), 1.0 / 20);
  EXPECT_DOUBLE_EQ(c.reward().factories_lost(), -3.0);
  EXPECT_DOUBLE_EQ(c.ppo().learning_rate(), 1.6166e-3);
  EXPECT_EQ(c.ppo().anneal_env_steps(), 1000000000);
  EXPECT_DOUBLE_EQ(c.ppo().gamma(), 0.99460);
  EXPECT_DOUBLE_EQ(c.ppo().gae_lambda(), 0.93223);
  EXPECT_DOUBLE_EQ(c.ppo().clip_coef(), 0.14335);
  EXPECT_EQ(c.ppo().update_epochs(), 7);
  EXPECT_EQ(c.ppo().minibatch_size(), 128);
  EXPECT_EQ(c.ppo().num_steps(), 64);
  EXPECT_DOUBLE_EQ(c.ppo().ent_coef(), 0.0024085);
  EXPECT_DOUBLE_EQ(c.ppo().vf_coef(), 0.27346);
  EXPECT_DOUBLE_EQ(c.ppo().max_grad_norm(), 0.28979);
  EXPECT_DOUBLE_EQ(c.ppo().adam_eps(), 1e-5);
  EXPECT_TRUE(c.ppo().norm_adv());
  EXPECT_FALSE(c.ppo().sum_all_components());
  EXPECT_EQ(c.self_play().mixture(), "1:paper");
  EXPECT_EQ(c.self_play().pool_size(), 5);
  EXPECT_EQ(c.self_play().eviction(), "fifo");
  EXPECT_EQ(c.logging().run_dir(), "runs/local");
  EXPECT_EQ(c.total_env_steps(), 0);
  EXPECT_THAT(ValidateRunConfig(c), IsOk());
  EXPECT_EQ(FeatureNames(c), rl::PaperPlusGlobalFeatureNames());
  EXPECT_EQ(c.model().critic_pool(), "scaled_mean");
}

TEST(RunConfigDefaults, EmptyPathAndEmptyFileLoadTheDefaults) {
  ASSERT_OK_AND_ASSIGN(proto::RunConfig from_nothing, LoadRunConfig("", {}));
  EXPECT_EQ(from_nothing.ByteSizeLong(), 0u);
  TempFile empty("# nothing but a comment\n");
  ASSERT_OK_AND_ASSIGN(proto::RunConfig from_file,
                       LoadRunConfig(empty.path(), {}));
  EXPECT_EQ(from_file.ByteSizeLong(), 0u);
}

TEST(RunConfigDeploy, SmallConfigLoads) {
  ASSERT_OK_AND_ASSIGN(proto::RunConfig c,
                       LoadRunConfig(ConfigPath("small.textproto"), {}));
  EXPECT_EQ(c.model().preset(), "small");
  EXPECT_EQ(c.env().num_envs(), 8);
  EXPECT_EQ(c.env().num_threads(), 2);
  EXPECT_EQ(c.ppo().num_steps(), 32);
  EXPECT_EQ(c.self_play().snapshot_every_updates(), 5);
  EXPECT_EQ(c.logging().run_dir(), "runs/small");
  // The paper's optimisation constants are kept.
  EXPECT_DOUBLE_EQ(c.ppo().learning_rate(), 1.6166e-3);
  EXPECT_DOUBLE_EQ(c.ppo().gamma(), 0.99460);
  EXPECT_DOUBLE_EQ(c.ppo().gae_lambda(), 0.93223);
  EXPECT_DOUBLE_EQ(c.ppo().clip_coef(), 0.14335);
  EXPECT_LE(c.ppo().minibatch_size(), c.env().num_envs() * c.ppo().num_steps());
}

// The behaviour-cloning config is the small one with the teacher's placement
// and transfers and a bc section.
TEST(RunConfigDeploy, BcConfigLoads) {
  ASSERT_OK_AND_ASSIGN(proto::RunConfig bc,
                       LoadRunConfig(ConfigPath("bc.textproto"), {}));
  ASSERT_OK_AND_ASSIGN(proto::RunConfig small,
                       LoadRunConfig(ConfigPath("small.textproto"), {}));
  EXPECT_EQ(bc.env().placement(), "improved");
  EXPECT_TRUE(bc.env().whole_cargo_transfers());
  EXPECT_EQ(bc.bc().teacher(), "lichen_grower");
  EXPECT_EQ(bc.bc().games(), 1000);
  EXPECT_EQ(bc.bc().epochs(), 2);
  EXPECT_EQ(bc.bc().dagger_rounds(), 1);
  EXPECT_EQ(bc.bc().dagger_games(), 48);
  EXPECT_DOUBLE_EQ(bc.bc().turn_fraction(), 0.1);
  EXPECT_DOUBLE_EQ(bc.bc().dagger_turn_fraction(), 0.5);
  EXPECT_EQ(bc.bc().average_last_epochs(), 2);
  EXPECT_EQ(bc.logging().run_dir(), "runs/bc");
  // The mean of the last epochs is one way to choose the weights, so it
  // cannot go with the others.
  for (const char* other : {"bc.validation_games=4", "bc.ema_decay=0.9"}) {
    const absl::Status both =
        LoadRunConfig(ConfigPath("bc.textproto"), {other}).status();
    EXPECT_THAT(both.message(),
                HasSubstr("bc.average_last_epochs cannot be combined"))
        << other;
  }
  bc.clear_bc();
  bc.mutable_env()->clear_placement();
  bc.mutable_env()->clear_whole_cargo_transfers();
  bc.mutable_logging()->clear_run_dir();
  small.mutable_logging()->clear_run_dir();
  EXPECT_EQ(bc.DebugString(), small.DebugString());
}

TEST(RunConfigDeploy, PaperConfigLoads) {
  ASSERT_OK_AND_ASSIGN(proto::RunConfig c,
                       LoadRunConfig(ConfigPath("paper.textproto"), {}));
  EXPECT_EQ(c.model().preset(), "paper");
  EXPECT_EQ(c.env().num_envs(), 256);
  EXPECT_EQ(c.ppo().num_steps(), 64);
  EXPECT_EQ(c.ppo().update_epochs(), 7);
  EXPECT_EQ(c.self_play().snapshot_every_updates(), 50);
  EXPECT_EQ(c.total_env_steps(), 220000000);
  // Spelling out the defaults does not change the effective config.
  proto::RunConfig defaults;
  EXPECT_DOUBLE_EQ(c.ppo().learning_rate(), defaults.ppo().learning_rate());
  EXPECT_DOUBLE_EQ(c.ppo().gamma(), defaults.ppo().gamma());
  EXPECT_DOUBLE_EQ(c.ppo().gae_lambda(), defaults.ppo().gae_lambda());
  EXPECT_DOUBLE_EQ(c.ppo().clip_coef(), defaults.ppo().clip_coef());
  EXPECT_DOUBLE_EQ(c.ppo().ent_coef(), defaults.ppo().ent_coef());
  EXPECT_DOUBLE_EQ(c.ppo().vf_coef(), defaults.ppo().vf_coef());
  EXPECT_DOUBLE_EQ(c.ppo().max_grad_norm(), defaults.ppo().max_grad_norm());
  ASSERT_OK_AND_ASSIGN(nn::ModelShape shape, ModelShapeOf(c));
  EXPECT_THAT(shape.stage_channels, ElementsAre(32, 64, 128, 256));
  EXPECT_EQ(shape.in_channels, 17);
}

TEST(RunConfigDeploy, OverridesApplyAfterTheFile) {
  ASSERT_OK_AND_ASSIGN(
      proto::RunConfig c,
      LoadRunConfig(
          ConfigPath("small.textproto"),
          {"env.num_envs=4", "ppo.learning_rate=3e-4", "env.num_envs=6"}));
  EXPECT_EQ(c.env().num_envs(), 6);
  EXPECT_DOUBLE_EQ(c.ppo().learning_rate(), 3e-4);
  EXPECT_EQ(c.logging().run_dir(), "runs/small");
}

TEST(RunConfigDeploy, LoadValidatesAfterTheOverrides) {
  EXPECT_THAT(LoadRunConfig(ConfigPath("small.textproto"), {"ppo.gamma=1.5"}),
              StatusIs(kInvalid, AllOf(HasSubstr("small.textproto"),
                                       HasSubstr("ppo.gamma"))));
  EXPECT_THAT(LoadRunConfig("", {"ppo.gama=1"}),
              StatusIs(kInvalid, HasSubstr("gama")));
}

TEST(RunConfigDeploy, DeviceAndLearnerRankFieldsAreValidated) {
  EXPECT_THAT(
      LoadRunConfig("", {"device=gpu"}),
      StatusIs(kInvalid, HasSubstr("device must be \"cpu\" or \"cuda\"")));
  EXPECT_THAT(LoadRunConfig("", {"learner.peer_timeout_seconds=0"}),
              StatusIs(kInvalid, HasSubstr("learner.peer_timeout_seconds")));
  EXPECT_THAT(
      LoadRunConfig("", {"learner.weight_check_every_updates=-1"}),
      StatusIs(kInvalid, HasSubstr("learner.weight_check_every_updates")));
  ASSERT_OK_AND_ASSIGN(proto::RunConfig c, LoadRunConfig("", {"device=cuda"}));
  EXPECT_EQ(c.device(), "cuda");
  EXPECT_EQ(c.learner().weight_check_every_updates(), 10);
}

// ---------------------------------------------------------------------------
// Text format.
// ---------------------------------------------------------------------------

TEST(RunConfigText, SyntaxErrorNamesFileLineAndColumn) {
  proto::RunConfig c;
  const absl::Status s = config::ParseTextConfig(
      "env {\n  num_envs: 4\n  num_threads 2 x\n}\n", "my.textproto", c);
  EXPECT_THAT(s,
              StatusIs(kInvalid, MatchesRegex("my\\.textproto:3:[0-9]+: .*")))
      << s;
}

TEST(RunConfigText, LineAndColumnAreOneBased) {
  proto::RunConfig c;
  // The stray '}' is the third character of line 2.
  EXPECT_THAT(config::ParseTextConfig("max_updates: 1\n  }\n", "f", c),
              StatusIs(kInvalid, HasSubstr("f:2:3: ")));
}

TEST(RunConfigText, UnknownFieldIsAnError) {
  proto::RunConfig c;
  const absl::Status s =
      config::ParseTextConfig("ppo {\n  gama: 0.9\n}\n", "x.textproto", c);
  EXPECT_THAT(s, StatusIs(kInvalid, AllOf(HasSubstr("x.textproto:2:"),
                                          HasSubstr("gama"))));
  EXPECT_EQ(c.ByteSizeLong(), 0u);  // cleared on error
}

TEST(RunConfigText, WrongValueTypeIsAnError) {
  proto::RunConfig c;
  EXPECT_THAT(config::ParseTextConfig("env { num_envs: 2.5 }", "t", c),
              StatusIs(kInvalid, HasSubstr("t:1:")));
  EXPECT_THAT(config::ParseTextConfig("env { num_envs: 99999999999 }", "t", c),
              StatusIs(kInvalid, HasSubstr("t:1:")));
}

TEST(RunConfigText, ParseClearsTheMessageFirst) {
  proto::RunConfig c;
  c.set_max_updates(3);
  ASSERT_OK(config::ParseTextConfig("total_env_steps: 7", "t", c));
  EXPECT_FALSE(c.has_max_updates());
  EXPECT_EQ(c.total_env_steps(), 7);
}

TEST(RunConfigText, MissingFileIsNotFound) {
  proto::RunConfig c;
  EXPECT_THAT(config::ReadTextConfig("/nonexistent/dir/x.textproto", c),
              StatusIs(absl::StatusCode::kNotFound,
                       HasSubstr("/nonexistent/dir/x.textproto")));
  EXPECT_THAT(LoadRunConfig("/nonexistent/x.textproto", {}),
              StatusIs(absl::StatusCode::kNotFound));
}

TEST(RunConfigText, ReadFileErrorsNameThePath) {
  TempFile bad("env { num_envs: }\n");
  proto::RunConfig c;
  EXPECT_THAT(config::ReadTextConfig(bad.path(), c),
              StatusIs(kInvalid, HasSubstr(bad.path() + ":1:")));
}

TEST(RunConfigText, ToTextRoundTrips) {
  proto::RunConfig c;
  c.mutable_env()->set_num_envs(12);
  c.mutable_ppo()->set_learning_rate(3e-4);
  c.mutable_model()->add_stage_channels(16);
  c.mutable_model()->add_stage_channels(24);
  c.mutable_self_play()->set_mixture("0.5:paper, 0.5:uniform:latest");
  const std::string text = config::ToTextConfig(c);
  proto::RunConfig back;
  ASSERT_OK(config::ParseTextConfig(text, "roundtrip", back));
  EXPECT_EQ(back.SerializeAsString(), c.SerializeAsString());
}

TEST(RunConfigText, MaterializeDefaultsSpellsOutEveryField) {
  proto::RunConfig c;
  config::MaterializeDefaults(c);
  EXPECT_TRUE(c.has_env());
  EXPECT_TRUE(c.env().has_num_envs());
  EXPECT_TRUE(c.ppo().has_gamma());
  EXPECT_TRUE(c.has_max_minutes());
  EXPECT_EQ(c.model().stage_channels_size(), 0);  // repeated: left alone
  EXPECT_DOUBLE_EQ(c.ppo().gamma(), 0.99460);
  EXPECT_THAT(config::ToTextConfig(c), HasSubstr("num_envs: 8"));
}

// ---------------------------------------------------------------------------
// Overrides.
// ---------------------------------------------------------------------------

TEST(RunConfigOverride, Int32) {
  proto::RunConfig c;
  ASSERT_OK(Override(c, "env.num_envs=16"));
  EXPECT_EQ(c.env().num_envs(), 16);
  ASSERT_OK(Override(c, "ppo.update_epochs=-3"));
  EXPECT_EQ(c.ppo().update_epochs(), -3);  // parses; validation rejects
  EXPECT_THAT(
      Override(c, "env.num_envs=2.5"),
      StatusIs(kInvalid, AllOf(HasSubstr("env.num_envs"), HasSubstr("int32"))));
  EXPECT_THAT(Override(c, "env.num_envs=12abc"),
              StatusIs(kInvalid, HasSubstr("env.num_envs")));
  EXPECT_THAT(Override(c, "env.num_envs="),
              StatusIs(kInvalid, HasSubstr("env.num_envs")));
  EXPECT_EQ(c.env().num_envs(), 16);  // unchanged by the failures
}

TEST(RunConfigOverride, IntRangeOverflow) {
  proto::RunConfig c;
  ASSERT_OK(Override(c, "env.num_envs=2147483647"));
  EXPECT_EQ(c.env().num_envs(), 2147483647);
  EXPECT_THAT(Override(c, "env.num_envs=2147483648"),
              StatusIs(kInvalid, AllOf(HasSubstr("env.num_envs"),
                                       HasSubstr("2147483647"))));
  ASSERT_OK(Override(c, "total_env_steps=9223372036854775807"));
  EXPECT_EQ(c.total_env_steps(), INT64_MAX);
  EXPECT_THAT(Override(c, "total_env_steps=9223372036854775808"),
              StatusIs(kInvalid, HasSubstr("total_env_steps")));
  // uint64: no negatives, the full unsigned range.
  ASSERT_OK(Override(c, "env.seed=18446744073709551615"));
  EXPECT_EQ(c.env().seed(), UINT64_MAX);
  EXPECT_THAT(
      Override(c, "env.seed=-1"),
      StatusIs(kInvalid, AllOf(HasSubstr("env.seed"), HasSubstr("uint64"))));
  EXPECT_THAT(Override(c, "env.seed=18446744073709551616"),
              StatusIs(kInvalid, HasSubstr("env.seed")));
}

TEST(RunConfigOverride, Double) {
  proto::RunConfig c;
  ASSERT_OK(Override(c, "ppo.learning_rate=3e-4"));
  EXPECT_DOUBLE_EQ(c.ppo().learning_rate(), 3e-4);
  ASSERT_OK(Override(c, "max_minutes=90"));
  EXPECT_DOUBLE_EQ(c.max_minutes(), 90.0);
  ASSERT_OK(Override(c, "reward.lights_lost=-0.5"));
  EXPECT_DOUBLE_EQ(c.reward().lights_lost(), -0.5);
  EXPECT_THAT(Override(c, "ppo.learning_rate=fast"),
              StatusIs(kInvalid, AllOf(HasSubstr("ppo.learning_rate"),
                                       HasSubstr("double"))));
}

TEST(RunConfigOverride, NonFiniteDoubleRejected) {
  proto::RunConfig c;
  for (const char* bad : {"nan", "inf", "-inf", "1e400", "infinity"}) {
    EXPECT_THAT(
        Override(c, std::string("ppo.gamma=") + bad),
        StatusIs(kInvalid, AllOf(HasSubstr("ppo.gamma"), HasSubstr("finite"))))
        << bad;
  }
  EXPECT_FALSE(c.ppo().has_gamma());
}

TEST(RunConfigOverride, Bool) {
  proto::RunConfig c;
  ASSERT_OK(Override(c, "ppo.norm_adv=false"));
  EXPECT_FALSE(c.ppo().norm_adv());
  ASSERT_OK(Override(c, "ppo.norm_adv=1"));
  EXPECT_TRUE(c.ppo().norm_adv());
  ASSERT_OK(Override(c, "ppo.norm_adv=0"));
  EXPECT_FALSE(c.ppo().norm_adv());
  ASSERT_OK(Override(c, "ppo.norm_adv=true"));
  EXPECT_TRUE(c.ppo().norm_adv());
  for (const char* bad : {"yes", "True", "2", ""}) {
    EXPECT_THAT(
        Override(c, std::string("ppo.norm_adv=") + bad),
        StatusIs(kInvalid, AllOf(HasSubstr("ppo.norm_adv"), HasSubstr("bool"))))
        << bad;
  }
}

TEST(RunConfigOverride, StringTakenAsIs) {
  proto::RunConfig c;
  ASSERT_OK(Override(c, "self_play.mixture=0.5:paper, 0.5:uniform:latest"));
  EXPECT_EQ(c.self_play().mixture(), "0.5:paper, 0.5:uniform:latest");
  // Only the first '=' splits.
  ASSERT_OK(Override(c, "self_play.mixture=1:pfsp_hard:oldest_fraction=0.5"));
  EXPECT_EQ(c.self_play().mixture(), "1:pfsp_hard:oldest_fraction=0.5");
  ASSERT_OK(Override(c, "logging.run_dir="));
  EXPECT_TRUE(c.logging().has_run_dir());
  EXPECT_EQ(c.logging().run_dir(), "");
  ASSERT_OK(Override(c, " logging.run_dir = runs/x"));  // the path is trimmed
  EXPECT_EQ(c.logging().run_dir(), " runs/x");
}

TEST(RunConfigOverride, RepeatedListReplacesContents) {
  proto::RunConfig c;
  ASSERT_OK(Override(c, "model.stage_channels=32,64"));
  EXPECT_THAT(c.model().stage_channels(), ElementsAre(32, 64));
  ASSERT_OK(Override(c, "model.stage_channels= 8, 16 ,24"));
  EXPECT_THAT(c.model().stage_channels(), ElementsAre(8, 16, 24));
  EXPECT_THAT(Override(c, "model.stage_channels=8,x"),
              StatusIs(kInvalid, HasSubstr("model.stage_channels")));
  EXPECT_THAT(Override(c, "model.stage_channels=8,,16"),
              StatusIs(kInvalid, HasSubstr("model.stage_channels")));
  EXPECT_THAT(c.model().stage_channels(), ElementsAre(8, 16, 24));
  ASSERT_OK(Override(c, "model.stage_channels="));
  EXPECT_EQ(c.model().stage_channels_size(), 0);

  ASSERT_OK(Override(c, "features.planes=rubble,ice,turn_progress"));
  EXPECT_THAT(c.features().planes(),
              ElementsAre("rubble", "ice", "turn_progress"));
  EXPECT_EQ(FeatureNames(c),
            (std::vector<std::string>{"rubble", "ice", "turn_progress"}));
}

TEST(RunConfigOverride, NestedMessagesAreCreated) {
  proto::RunConfig c;
  EXPECT_FALSE(c.has_self_play());
  ASSERT_OK(Override(c, "self_play.pool_size=9"));
  EXPECT_TRUE(c.has_self_play());
  EXPECT_EQ(c.self_play().pool_size(), 9);
  EXPECT_EQ(c.self_play().eviction(), "fifo");  // siblings keep defaults
  EXPECT_FALSE(c.has_env());
}

TEST(RunConfigOverride, UnknownPathListsKnownFields) {
  proto::RunConfig c;
  const absl::Status top = Override(c, "ppp.gamma=0.9");
  EXPECT_THAT(top, StatusIs(kInvalid, AllOf(HasSubstr("'ppp'"),
                                            HasSubstr("env, features, model"),
                                            HasSubstr("torch_threads"))))
      << top;
  const absl::Status nested = Override(c, "ppo.gama=0.9");
  EXPECT_THAT(
      nested,
      StatusIs(kInvalid,
               AllOf(HasSubstr("ppo.gama"), HasSubstr("luxrl.proto.PpoConfig"),
                     HasSubstr("learning_rate"), HasSubstr("gae_lambda"))))
      << nested;
  EXPECT_FALSE(c.has_ppo());  // nothing created on failure
}

TEST(RunConfigOverride, PathThroughScalarIsAnError) {
  proto::RunConfig c;
  EXPECT_THAT(Override(c, "ppo.gamma.x=1"),
              StatusIs(kInvalid, AllOf(HasSubstr("ppo.gamma"),
                                       HasSubstr("not a message"))));
  EXPECT_THAT(Override(c, "model.stage_channels.x=1"),
              StatusIs(kInvalid, HasSubstr("model.stage_channels")));
  EXPECT_FALSE(c.has_ppo());
  EXPECT_FALSE(c.has_model());
}

TEST(RunConfigOverride, MalformedAssignments) {
  proto::RunConfig c;
  EXPECT_THAT(Override(c, "ppo.gamma"),
              StatusIs(kInvalid, HasSubstr("PATH=VALUE")));
  EXPECT_THAT(Override(c, "=3"), StatusIs(kInvalid, HasSubstr("empty")));
  EXPECT_THAT(Override(c, "ppo..gamma=1"),
              StatusIs(kInvalid, HasSubstr("empty component")));
  EXPECT_THAT(Override(c, "ppo=1"),
              StatusIs(kInvalid, AllOf(HasSubstr("is a message"),
                                       HasSubstr("learning_rate"))));
}

TEST(RunConfigOverride, ApplyOverridesStopsAtTheFirstError) {
  proto::RunConfig c;
  EXPECT_THAT(config::ApplyOverrides(
                  {"env.num_envs=3", "env.bogus=1", "env.num_threads=4"}, c),
              StatusIs(kInvalid, HasSubstr("env.bogus")));
  EXPECT_EQ(c.env().num_envs(), 3);
  EXPECT_FALSE(c.env().has_num_threads());
}

// ---------------------------------------------------------------------------
// Validation.
// ---------------------------------------------------------------------------

struct BadField {
  std::string override;  // applied to the defaults
  std::string field;     // must appear in the error
};

TEST(RunConfigValidate, RejectsEachBadField) {
  const std::vector<BadField> cases = {
      {"env.num_envs=0", "env.num_envs"},
      {"env.num_envs=4097", "env.num_envs"},
      {"env.num_threads=0", "env.num_threads"},
      {"env.num_threads=257", "env.num_threads"},
      {"env.placement=best", "env.placement"},
      {"features.planes=rubble,nope", "features.planes"},
      {"features.planes=rubble,rubble", "features.planes"},
      {"model.preset=huge", "model"},
      {"model.stage_channels=0", "model"},
      {"model.head_hidden=0", "model"},
      {"model.encoder=densenet", "model.encoder"},
      {"bc.turn_fraction=0", "bc.turn_fraction"},
      {"bc.dagger_turn_fraction=1.5", "bc.dagger_turn_fraction"},
      {"bc.validation_games=-2", "bc.validation_games"},
      {"bc.validation_first_seed=-1", "bc.validation_first_seed"},
      {"bc.ema_decay=1", "bc.ema_decay must be in [0, 1), got 1"},
      {"bc.ema_decay=-0.5", "bc.ema_decay"},
      {"bc.last_learning_rate=0", "bc.last_learning_rate"},
      // The defaults train 4 epochs.
      {"bc.average_last_epochs=5", "bc.average_last_epochs must be in 0..4"},
      {"bc.average_last_epochs=-1", "bc.average_last_epochs"},
      {"reward.dense_until_env_steps=-1", "reward.dense_until_env_steps"},
      {"ppo.learning_rate=-1e-3", "ppo.learning_rate"},
      {"ppo.anneal_env_steps=-1", "ppo.anneal_env_steps"},
      {"ppo.gamma=1.5", "ppo.gamma must be in [0, 1], got 1.5"},
      {"ppo.gamma=-0.1", "ppo.gamma"},
      {"ppo.gae_lambda=1.01", "ppo.gae_lambda"},
      {"ppo.clip_coef=0", "ppo.clip_coef"},
      {"ppo.update_epochs=0", "ppo.update_epochs"},
      {"ppo.minibatch_size=0", "ppo.minibatch_size"},
      {"ppo.num_steps=0", "ppo.num_steps"},
      {"ppo.max_grad_norm=0", "ppo.max_grad_norm"},
      {"ppo.adam_eps=0", "ppo.adam_eps"},
      {"self_play.mixture=", "self_play.mixture"},
      {"self_play.mixture=1:best", "self_play.mixture"},
      {"self_play.mixture=0:paper", "self_play.mixture"},
      {"self_play.mixture=1:paper:oldest_fraction=2", "self_play.mixture"},
      {"self_play.snapshot_every_updates=0",
       "self_play.snapshot_every_updates"},
      {"self_play.pool_size=0", "self_play.pool_size"},
      {"self_play.eviction=random", "self_play.eviction"},
      {"logging.run_dir=", "logging.run_dir"},
      {"logging.checkpoint_every_updates=0",
       "logging.checkpoint_every_updates"},
      {"logging.log_every_updates=0", "logging.log_every_updates"},
      {"total_env_steps=-1", "total_env_steps"},
      {"max_updates=-1", "max_updates"},
      {"max_minutes=-1", "max_minutes"},
      {"torch_threads=-1", "torch_threads"},
  };
  for (const BadField& bad : cases) {
    proto::RunConfig c;
    ASSERT_OK(Override(c, bad.override)) << bad.override;
    EXPECT_THAT(ValidateRunConfig(c), StatusIs(kInvalid, HasSubstr(bad.field)))
        << bad.override;
  }
}

TEST(RunConfigValidate, RejectsNonFiniteValuesSetDirectly) {
  // Overrides refuse non-finite numbers, but a config built in code or a
  // text file ("inf") may hold them.
  const double inf = std::numeric_limits<double>::infinity();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const std::vector<
      std::pair<std::string, std::function<void(proto::RunConfig&)>>>
      cases = {
          {"ppo.learning_rate",
           [&](proto::RunConfig& c) {
             c.mutable_ppo()->set_learning_rate(inf);
           }},
          {"ppo.gamma",
           [&](proto::RunConfig& c) { c.mutable_ppo()->set_gamma(nan); }},
          {"ppo.clip_coef",
           [&](proto::RunConfig& c) { c.mutable_ppo()->set_clip_coef(inf); }},
          {"ppo.ent_coef",
           [&](proto::RunConfig& c) { c.mutable_ppo()->set_ent_coef(nan); }},
          {"ppo.vf_coef",
           [&](proto::RunConfig& c) { c.mutable_ppo()->set_vf_coef(-inf); }},
          {"ppo.max_grad_norm",
           [&](proto::RunConfig& c) {
             c.mutable_ppo()->set_max_grad_norm(nan);
           }},
          {"reward.ice_dug",
           [&](proto::RunConfig& c) { c.mutable_reward()->set_ice_dug(inf); }},
          {"reward.factories_lost",
           [&](proto::RunConfig& c) {
             c.mutable_reward()->set_factories_lost(nan);
           }},
          {"reward.lichen_scale",
           [&](proto::RunConfig& c) {
             c.mutable_reward()->set_lichen_scale(inf);
           }},
          {"max_minutes", [&](proto::RunConfig& c) { c.set_max_minutes(inf); }},
      };
  for (const auto& [field, set] : cases) {
    proto::RunConfig c;
    set(c);
    EXPECT_THAT(ValidateRunConfig(c), StatusIs(kInvalid, HasSubstr(field)))
        << field;
  }
  proto::RunConfig from_text;
  ASSERT_OK(config::ParseTextConfig("ppo { vf_coef: inf }", "t", from_text));
  EXPECT_THAT(ValidateRunConfig(from_text),
              StatusIs(kInvalid, HasSubstr("ppo.vf_coef")));
}

TEST(RunConfigValidate, ReportsEveryProblem) {
  proto::RunConfig c;
  ASSERT_OK(config::ApplyOverrides(
      {"env.num_envs=0", "ppo.gamma=2", "logging.run_dir="}, c));
  EXPECT_THAT(ValidateRunConfig(c),
              StatusIs(kInvalid,
                       AllOf(HasSubstr("env.num_envs"), HasSubstr("ppo.gamma"),
                             HasSubstr("logging.run_dir"))));
}

TEST(RunConfigValidate, AcceptsBoundariesAndAlternatives) {
  proto::RunConfig c;
  ASSERT_OK(config::ApplyOverrides(
      {"env.num_envs=4096", "env.num_threads=256", "env.placement=improved",
       "ppo.gamma=1", "ppo.gae_lambda=0", "ppo.learning_rate=0",
       "self_play.eviction=lowest_rating",
       "self_play.mixture=0.35:uniform:latest, 0.5:pfsp_hard, "
       "0.15:pfsp_hard:oldest_fraction=0.5",
       "model.preset=paper", "features.planes=is_day,rubble,turn_progress",
       "reward.dense_until_env_steps=0"},
      c));
  EXPECT_THAT(ValidateRunConfig(c), IsOk());
}

// ---------------------------------------------------------------------------
// Mapping onto the modules' configs.
// ---------------------------------------------------------------------------

TEST(RunConfigMapping, BatchedEnvConfigOfDefaults) {
  ASSERT_OK_AND_ASSIGN(rl::BatchedEnvConfig e,
                       BatchedEnvConfigOf(proto::RunConfig()));
  EXPECT_EQ(e.num_envs, 8);
  EXPECT_EQ(e.num_threads, 1);
  EXPECT_EQ(e.seed, 1u);
  EXPECT_EQ(e.features, rl::PaperPlusGlobalFeatureNames());
  EXPECT_EQ(e.placement.policy, rl::PlacementPolicy::kPublished);
  EXPECT_TRUE(e.decode.skip_unchanged_queue);
  EXPECT_EQ(e.env.map_size, 48);
  EXPECT_EQ(e.curriculum.dense_until_env_steps, 100000000);
  EXPECT_DOUBLE_EQ(e.curriculum.dense_gamma, 0.99460);
  EXPECT_DOUBLE_EQ(e.curriculum.dense_lambda, 0.93223);
  EXPECT_DOUBLE_EQ(e.curriculum.lichen_scale, 0.0);
  const rl::DenseRewardCoefficients published;
  EXPECT_DOUBLE_EQ(e.curriculum.dense.ice_dug, published.ice_dug);
  EXPECT_DOUBLE_EQ(e.curriculum.dense.water_produced, published.water_produced);
  EXPECT_DOUBLE_EQ(e.curriculum.dense.ore_dug, published.ore_dug);
  EXPECT_DOUBLE_EQ(e.curriculum.dense.metal_produced, published.metal_produced);
  EXPECT_DOUBLE_EQ(e.curriculum.dense.lights_built, published.lights_built);
  EXPECT_DOUBLE_EQ(e.curriculum.dense.heavies_built, published.heavies_built);
  EXPECT_DOUBLE_EQ(e.curriculum.dense.lights_lost, published.lights_lost);
  EXPECT_DOUBLE_EQ(e.curriculum.dense.heavies_lost, published.heavies_lost);
  EXPECT_DOUBLE_EQ(e.curriculum.dense.lichen, published.lichen);
  EXPECT_DOUBLE_EQ(e.curriculum.dense.factories_lost, published.factories_lost);
}

TEST(RunConfigMapping, BatchedEnvConfigOfMapsEveryField) {
  proto::RunConfig c;
  ASSERT_OK(config::ApplyOverrides({"env.num_envs=5",
                                    "env.num_threads=3",
                                    "env.seed=77",
                                    "env.placement=improved",
                                    "env.skip_unchanged_queue=false",
                                    "features.planes=ice,ore,team_units",
                                    "reward.dense_until_env_steps=1234",
                                    "reward.lichen_scale=0.001",
                                    "reward.ice_dug=1",
                                    "reward.water_produced=2",
                                    "reward.ore_dug=3",
                                    "reward.metal_produced=4",
                                    "reward.lights_built=5",
                                    "reward.heavies_built=6",
                                    "reward.lights_lost=-7",
                                    "reward.heavies_lost=-8",
                                    "reward.lichen=9",
                                    "reward.factories_lost=-10",
                                    "ppo.gamma=0.9",
                                    "ppo.gae_lambda=0.8"},
                                   c));
  ASSERT_OK_AND_ASSIGN(rl::BatchedEnvConfig e, BatchedEnvConfigOf(c));
  EXPECT_EQ(e.num_envs, 5);
  EXPECT_EQ(e.num_threads, 3);
  EXPECT_EQ(e.seed, 77u);
  EXPECT_EQ(e.placement.policy, rl::PlacementPolicy::kImproved);
  EXPECT_FALSE(e.decode.skip_unchanged_queue);
  EXPECT_THAT(e.features, ElementsAre("ice", "ore", "team_units"));
  EXPECT_EQ(e.curriculum.dense_until_env_steps, 1234);
  EXPECT_DOUBLE_EQ(e.curriculum.lichen_scale, 0.001);
  EXPECT_DOUBLE_EQ(e.curriculum.dense_gamma, 0.9);
  EXPECT_DOUBLE_EQ(e.curriculum.dense_lambda, 0.8);
  const rl::DenseRewardCoefficients& d = e.curriculum.dense;
  EXPECT_DOUBLE_EQ(d.ice_dug, 1);
  EXPECT_DOUBLE_EQ(d.water_produced, 2);
  EXPECT_DOUBLE_EQ(d.ore_dug, 3);
  EXPECT_DOUBLE_EQ(d.metal_produced, 4);
  EXPECT_DOUBLE_EQ(d.lights_built, 5);
  EXPECT_DOUBLE_EQ(d.heavies_built, 6);
  EXPECT_DOUBLE_EQ(d.lights_lost, -7);
  EXPECT_DOUBLE_EQ(d.heavies_lost, -8);
  EXPECT_DOUBLE_EQ(d.lichen, 9);
  EXPECT_DOUBLE_EQ(d.factories_lost, -10);
}

TEST(RunConfigMapping, BatchedEnvConfigOfRejectsItsBadFields) {
  for (const char* bad :
       {"env.num_envs=0", "env.placement=x", "features.planes=nope",
        "ppo.gamma=2", "reward.dense_until_env_steps=-5"}) {
    proto::RunConfig c;
    ASSERT_OK(Override(c, bad));
    EXPECT_THAT(BatchedEnvConfigOf(c), StatusIs(kInvalid)) << bad;
  }
  // Fields it does not read do not matter to it.
  proto::RunConfig c;
  ASSERT_OK(Override(c, "logging.run_dir="));
  EXPECT_THAT(BatchedEnvConfigOf(c), IsOk());
}

TEST(RunConfigMapping, LeagueConfigOf) {
  ASSERT_OK_AND_ASSIGN(league::LeagueConfig d,
                       LeagueConfigOf(proto::RunConfig()));
  EXPECT_EQ(d.pool_limit, 5);
  EXPECT_EQ(d.eviction, league::Eviction::kFifo);
  const league::LeagueConfig defaults;
  EXPECT_EQ(d.trueskill.mu, defaults.trueskill.mu);
  EXPECT_EQ(d.payoff_decay, defaults.payoff_decay);

  proto::RunConfig c;
  ASSERT_OK(config::ApplyOverrides(
      {"self_play.pool_size=12", "self_play.eviction=lowest_rating"}, c));
  ASSERT_OK_AND_ASSIGN(league::LeagueConfig l, LeagueConfigOf(c));
  EXPECT_EQ(l.pool_limit, 12);
  EXPECT_EQ(l.eviction, league::Eviction::kLowestRating);

  ASSERT_OK(Override(c, "self_play.eviction=oldest"));
  EXPECT_THAT(LeagueConfigOf(c),
              StatusIs(kInvalid, HasSubstr("self_play.eviction")));
  ASSERT_OK(config::ApplyOverrides(
      {"self_play.eviction=fifo", "self_play.pool_size=0"}, c));
  EXPECT_THAT(LeagueConfigOf(c),
              StatusIs(kInvalid, HasSubstr("self_play.pool_size")));
}

TEST(RunConfigMapping, SamplerConfigOf) {
  ASSERT_OK_AND_ASSIGN(league::SamplerConfig d,
                       SamplerConfigOf(proto::RunConfig()));
  ASSERT_EQ(d.mixture.size(), 1u);
  EXPECT_EQ(d.mixture[0].mode, league::SamplingMode::kPaper);
  EXPECT_EQ(d.mixture[0].subset, league::Subset::kAll);
  EXPECT_TRUE(d.exclude_requester);

  proto::RunConfig c;
  ASSERT_OK(Override(c,
                     "self_play.mixture=0.35:uniform:latest, 0.5:pfsp_hard, "
                     "0.15:pfsp_hard:oldest_fraction=0.25"));
  ASSERT_OK_AND_ASSIGN(league::SamplerConfig s, SamplerConfigOf(c));
  ASSERT_EQ(s.mixture.size(), 3u);
  EXPECT_DOUBLE_EQ(s.mixture[0].weight, 0.35);
  EXPECT_EQ(s.mixture[0].mode, league::SamplingMode::kUniform);
  EXPECT_EQ(s.mixture[0].subset, league::Subset::kLatest);
  EXPECT_EQ(s.mixture[1].mode, league::SamplingMode::kPfspHard);
  EXPECT_EQ(s.mixture[2].subset, league::Subset::kOldestFraction);
  EXPECT_DOUBLE_EQ(s.mixture[2].oldest_fraction, 0.25);

  ASSERT_OK(Override(c, "self_play.mixture=1:nope"));
  EXPECT_THAT(SamplerConfigOf(c),
              StatusIs(kInvalid, HasSubstr("self_play.mixture")));
  ASSERT_OK(Override(c, "self_play.mixture=0:paper"));
  EXPECT_THAT(SamplerConfigOf(c),
              StatusIs(kInvalid, HasSubstr("self_play.mixture")));
}

TEST(RunConfigMapping, ModelShapeOf) {
  ASSERT_OK_AND_ASSIGN(nn::ModelShape small, ModelShapeOf(proto::RunConfig()));
  EXPECT_EQ(small.in_channels, 20);  // the paper's 17 + 3 global planes
  EXPECT_TRUE(small.critic_scaled_pool);
  EXPECT_EQ(small.height, 48);
  EXPECT_EQ(small.width, 48);
  EXPECT_THAT(small.stage_channels, ElementsAre(32));

  proto::RunConfig c;
  ASSERT_OK(config::ApplyOverrides(
      {"features.planes=is_day,rubble,ice", "model.stage_channels=8,16",
       "model.blocks_per_stage=1"},
      c));
  ASSERT_OK_AND_ASSIGN(nn::ModelShape custom, ModelShapeOf(c));
  EXPECT_EQ(custom.in_channels, 3);
  EXPECT_THAT(custom.stage_channels, ElementsAre(8, 16));
  EXPECT_EQ(custom.blocks_per_stage, 1);

  ASSERT_OK(Override(c, "features.planes=is_day,bogus"));
  EXPECT_THAT(ModelShapeOf(c),
              StatusIs(kInvalid, HasSubstr("features.planes")));
  ASSERT_OK(config::ApplyOverrides({"features.planes=", "model.preset=x"}, c));
  EXPECT_THAT(ModelShapeOf(c), StatusIs(kInvalid, HasSubstr("model")));
}

// ---------------------------------------------------------------------------
// Fingerprint and hash.
// ---------------------------------------------------------------------------

TEST(RunConfigFingerprint, EqualForEqualShapeAndFeatures) {
  const proto::RunConfig defaults;
  proto::RunConfig spelled_out;
  // The small preset written out field by field, plus unrelated changes.
  ASSERT_OK(config::ApplyOverrides(
      {"model.stage_channels=32", "model.blocks_per_stage=4",
       "model.head_hidden=32", "model.critic_hidden=64",
       "ppo.learning_rate=1e-4", "env.num_envs=64",
       "features.planes=" +
           [] {
             std::string all;
             for (const std::string& n : rl::PaperPlusGlobalFeatureNames()) {
               all += (all.empty() ? "" : ",") + n;
             }
             return all;
           }()},
      spelled_out));
  EXPECT_EQ(ModelFingerprint(defaults), ModelFingerprint(spelled_out));
  EXPECT_THAT(ModelFingerprint(defaults),
              AllOf(HasSubstr("shape:"), HasSubstr(";features:is_day,rubble")));
  EXPECT_NE(ConfigHash(defaults), ConfigHash(spelled_out));
}

TEST(RunConfigFingerprint, DiffersWhenShapeOrFeaturesDiffer) {
  const std::string base = ModelFingerprint(proto::RunConfig());
  const std::vector<std::string> changes = {
      "model.preset=paper",
      "model.blocks_per_stage=3",
      "model.stage_channels=48",
      "model.head_hidden=16",
      "model.critic_hidden=32",
      "model.se_reduction=8",
      // One more plane (changes the input channels too).
      "features.planes=is_day,rubble,ore,ice,lichen,is_resource,light_units,"
      "heavy_units,unit_ice,unit_ore,unit_power,unit_on_factory,factories,"
      "factory_ice,factory_ore,factory_water,factory_metal,turn_progress",
      // Same count, other order.
      "features.planes=rubble,is_day,ore,ice,lichen,is_resource,light_units,"
      "heavy_units,unit_ice,unit_ore,unit_power,unit_on_factory,factories,"
      "factory_ice,factory_ore,factory_water,factory_metal",
      // A critic that predicts standardised returns.
      "ppo.value_norm=true",
  };
  for (const std::string& change : changes) {
    proto::RunConfig c;
    ASSERT_OK(Override(c, change));
    ASSERT_OK(ValidateRunConfig(c)) << change;
    EXPECT_NE(ModelFingerprint(c), base) << change;
  }
}

TEST(RunConfigHash, StableAndSensitive) {
  const proto::RunConfig defaults;
  const std::string h = ConfigHash(defaults);
  EXPECT_THAT(h, MatchesRegex("[0-9a-f]{16}"));
  EXPECT_EQ(ConfigHash(defaults), h);
  // Spelling out a default does not change the effective config's hash.
  proto::RunConfig same;
  ASSERT_OK(
      config::ApplyOverrides({"ppo.gamma=0.9946", "env.num_envs=8"}, same));
  EXPECT_EQ(ConfigHash(same), h);
  // Any effective change does.
  proto::RunConfig other;
  ASSERT_OK(Override(other, "ppo.gamma=0.99"));
  EXPECT_NE(ConfigHash(other), h);
  // The deploy configs hash apart and reproducibly.
  ASSERT_OK_AND_ASSIGN(proto::RunConfig small,
                       LoadRunConfig(ConfigPath("small.textproto"), {}));
  ASSERT_OK_AND_ASSIGN(proto::RunConfig small_again,
                       LoadRunConfig(ConfigPath("small.textproto"), {}));
  EXPECT_EQ(ConfigHash(small), ConfigHash(small_again));
  EXPECT_NE(ConfigHash(small), h);
}

TEST(RunConfigHash, IsFnv1a64) {
  // The FNV reference test vectors (Fowler/Noll/Vo, test_fnv.c).
  EXPECT_EQ(Fnv1a64Hex(""), "cbf29ce484222325");
  EXPECT_EQ(Fnv1a64Hex("a"), "af63dc4c8601ec8c");
  EXPECT_EQ(Fnv1a64Hex("foobar"), "85944171f73967e8");
  // A config hashes its text with every default spelled out (the
  // deployment fields, left out, come back as their defaults).
  proto::RunConfig c;
  proto::RunConfig effective = c;
  config::MaterializeDefaults(effective);
  EXPECT_EQ(ConfigHash(c), Fnv1a64Hex(config::ToTextConfig(effective)));
}

// Hardening: a resumed run gets new ports and often a longer limit; its
// snapshots must keep the config hash to be adopted in the league.
TEST(RunConfigHash, DeploymentFieldsDoNotCount) {
  const std::string h = ConfigHash(proto::RunConfig());
  for (const char* change :
       {"cluster.segment_endpoint=tcp://127.0.0.1:0",
        "league.endpoint=tcp://10.0.0.1:7000", "logging.run_dir=elsewhere",
        "max_minutes=30", "max_updates=7", "total_env_steps=100",
        "torch_threads=2", "device=cuda"}) {
    proto::RunConfig c;
    ASSERT_OK(Override(c, change));
    EXPECT_EQ(ConfigHash(c), h) << change;
  }
}

}  // namespace
}  // namespace luxrl::config
