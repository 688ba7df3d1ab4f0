#include "learner/checkpoint.h"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::learner {
namespace {

namespace fs = std::filesystem;
using ::luxrl::StatusIs;
using ::testing::AllOf;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

nn::ModelShape TinyShape() {
  nn::ModelShape shape;
  shape.in_channels = 3;
  shape.height = shape.width = 8;
  shape.stage_channels = {4};
  shape.blocks_per_stage = 1;
  shape.head_hidden = 4;
  shape.critic_hidden = 4;
  return shape;
}

// A net, an optimizer that has taken one step (so it has state), and a
// checkpoint folder.
struct Fixture {
  nn::PolicyNet net{TinyShape()};
  torch::optim::Adam optimizer{net->parameters()};
  std::string dir;

  explicit Fixture(const std::string& name) {
    dir = (fs::path(::testing::TempDir()) /
           ("checkpoint_" +
            std::string(::testing::UnitTest::GetInstance()
                            ->current_test_info()
                            ->name()) +
            "_" + name))
              .string();
    fs::remove_all(dir);
    torch::Tensor loss = torch::zeros({});
    for (const torch::Tensor& p : net->parameters()) loss = loss + p.sum();
    loss.backward();
    optimizer.step();
  }
  absl::Status Write(int64_t update) {
    TrainerState state;
    state.update = update;
    state.env_steps = 100 * update;
    state.model_fingerprint = "tiny";
    return WriteCheckpoint(dir, net, optimizer, state, /*keep=*/10);
  }
  absl::StatusOr<LoadedCheckpoint> Read() {
    nn::PolicyNet other(TinyShape());
    torch::optim::Adam other_optimizer(other->parameters());
    return ReadLatestCheckpoint(dir, other, other_optimizer, "tiny");
  }
  std::string File(int64_t update, const std::string& name) const {
    char folder[32];
    std::snprintf(folder, sizeof(folder), "ckpt-%08lld",
                  static_cast<long long>(update));
    return dir + "/" + folder + "/" + name;
  }
};

std::string Slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void Spit(const std::string& path, const std::string& data) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << data;
}

TEST(CheckpointTest, RoundTripsWithoutSkipping) {
  Fixture f("a");
  ASSERT_OK(f.Write(3));
  ASSERT_OK_AND_ASSIGN(LoadedCheckpoint loaded, f.Read());
  EXPECT_EQ(loaded.state.update, 3);
  EXPECT_EQ(loaded.state.env_steps, 300);
  EXPECT_THAT(loaded.skipped, IsEmpty());
  EXPECT_TRUE(HasCheckpoint(f.dir));
}

// Hardening item 6: a flipped byte in optimizer.pt's tensor data and an
// edited state.json were accepted.
TEST(CheckpointTest, AFlippedByteOrAnEditIsDetected) {
  for (const std::string file : {"optimizer.pt", "model.pt", "state.json"}) {
    SCOPED_TRACE(file);
    Fixture f(file);
    ASSERT_OK(f.Write(1));
    std::string data = Slurp(f.File(1, file));
    ASSERT_GT(data.size(), 100u);
    if (file == "state.json") {
      const size_t at = data.find("\"env_steps\": 100");
      ASSERT_NE(at, std::string::npos);
      data.replace(at, 16, "\"env_steps\": 900");  // same size
    } else {
      data[data.size() * 3 / 4] ^= 0x10;  // inside the tensor data
    }
    Spit(f.File(1, file), data);
    EXPECT_THAT(f.Read().status(),
                StatusIs(absl::StatusCode::kDataLoss,
                         AllOf(HasSubstr("no intact checkpoint"),
                               HasSubstr(file + " does not match its checksum"))));
  }
}

TEST(CheckpointTest, FallsBackToTheNewestIntactCheckpoint) {
  Fixture f("a");
  for (int64_t u = 1; u <= 3; ++u) ASSERT_OK(f.Write(u));

  // LATEST missing.
  fs::remove(f.dir + "/LATEST");
  ASSERT_OK_AND_ASSIGN(LoadedCheckpoint loaded, f.Read());
  EXPECT_EQ(loaded.state.update, 3);
  ASSERT_EQ(loaded.skipped.size(), 1u);
  EXPECT_THAT(loaded.skipped[0], HasSubstr("LATEST"));
  EXPECT_TRUE(HasCheckpoint(f.dir));

  // LATEST dangling.
  Spit(f.dir + "/LATEST", "ckpt-00000009\n");
  ASSERT_OK_AND_ASSIGN(loaded, f.Read());
  EXPECT_EQ(loaded.state.update, 3);
  ASSERT_EQ(loaded.skipped.size(), 1u);
  EXPECT_THAT(loaded.skipped[0], HasSubstr("ckpt-00000009"));

  // The newest damaged: the one before it, and both reasons named.
  Spit(f.dir + "/LATEST", "ckpt-00000003\n");
  fs::remove(f.File(3, "MANIFEST"));
  ASSERT_OK_AND_ASSIGN(loaded, f.Read());
  EXPECT_EQ(loaded.state.update, 2);
  ASSERT_EQ(loaded.skipped.size(), 1u);
  EXPECT_THAT(loaded.skipped[0],
              AllOf(HasSubstr("ckpt-00000003"), HasSubstr("MANIFEST")));
}

TEST(CheckpointTest, NoCheckpointIsNotFound) {
  Fixture f("a");
  EXPECT_FALSE(HasCheckpoint(f.dir));
  EXPECT_THAT(f.Read().status(), StatusIs(absl::StatusCode::kNotFound));
}

TEST(CheckpointTest, AnotherModelIsRefusedWithoutFallback) {
  Fixture f("a");
  ASSERT_OK(f.Write(1));
  nn::PolicyNet other(TinyShape());
  torch::optim::Adam other_optimizer(other->parameters());
  EXPECT_THAT(ReadLatestCheckpoint(f.dir, other, other_optimizer, "big"),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       HasSubstr("holds another model")));
}

// The in-memory form that learner ranks share at start-up: the same state,
// weights and optimizer moments arrive; damage and another model are
// refused.
TEST(CheckpointTest, BytesRoundTripAndRefuseDamage) {
  Fixture f("bytes");
  TrainerState state;
  state.update = 7;
  state.env_steps = 700;
  state.run_id = 0x1234567890abcdefull;
  state.model_fingerprint = "tiny";
  ASSERT_OK_AND_ASSIGN(std::string bytes,
                       EncodeCheckpointBytes(f.net, f.optimizer, state));
  nn::PolicyNet other(TinyShape());
  torch::optim::Adam other_optimizer(other->parameters());
  ASSERT_OK_AND_ASSIGN(TrainerState got, DecodeCheckpointBytes(
                                             bytes, other, other_optimizer,
                                             "tiny"));
  EXPECT_TRUE(got == state);
  const auto a = f.net->parameters(), b = other->parameters();
  for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::equal(a[i], b[i]));
  // The optimizer's moments came too: both take the same next step.
  f.optimizer.zero_grad();
  other_optimizer.zero_grad();
  for (auto* net : {&f.net, &other}) {
    torch::Tensor loss = torch::zeros({});
    for (const torch::Tensor& p : (*net)->parameters()) loss = loss + p.sum();
    loss.backward();
  }
  f.optimizer.step();
  other_optimizer.step();
  for (size_t i = 0; i < a.size(); ++i) EXPECT_TRUE(torch::equal(a[i], b[i]));

  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x01;
  EXPECT_THAT(DecodeCheckpointBytes(flipped, other, other_optimizer, "tiny")
                  .status(),
              StatusIs(absl::StatusCode::kDataLoss));
  EXPECT_THAT(DecodeCheckpointBytes(bytes.substr(0, bytes.size() - 3), other,
                                    other_optimizer, "tiny")
                  .status(),
              StatusIs(absl::StatusCode::kDataLoss));
  EXPECT_THAT(DecodeCheckpointBytes("junk", other, other_optimizer, "tiny")
                  .status(),
              StatusIs(absl::StatusCode::kDataLoss));
  EXPECT_THAT(
      DecodeCheckpointBytes(bytes, other, other_optimizer, "big").status(),
      StatusIs(absl::StatusCode::kFailedPrecondition));
}

}  // namespace
}  // namespace luxrl::learner
