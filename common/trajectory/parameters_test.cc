#include "common/trajectory/parameters.h"

#include <string>
#include <vector>

#include "common/util/status_matchers.h"
#include "gtest/gtest.h"

namespace luxrl::trajectory {
namespace {

std::vector<std::string_view> Views(const std::vector<std::string>& frames) {
  return {frames.begin(), frames.end()};
}

ParameterInfo Info() {
  ParameterInfo info;
  info.run_id = 0xabcdef0123456789ULL;
  info.version = 7;
  info.model_fingerprint = "fp";
  info.value_norm_mean = 1.5;
  info.value_norm_std = 2.5;
  info.env_steps = 1234;
  info.learner_entry_id = 3;
  return info;
}

TEST(ParametersTest, ChunksJoinToTheWeights) {
  std::string weights(10000, '\0');
  for (size_t i = 0; i < weights.size(); ++i) weights[i] = static_cast<char>(i * 7);
  const std::vector<std::string> frames = EncodeParameters(Info(), weights, 3000);
  ASSERT_EQ(frames.size(), 4u);
  ASSERT_OK_AND_ASSIGN(DecodedParameters d, DecodeParameters(Views(frames), 1 << 20));
  EXPECT_EQ(d.weights, weights);
  EXPECT_EQ(d.info.run_id, Info().run_id);
  EXPECT_EQ(d.info.version, 7);
  EXPECT_EQ(d.info.value_norm_std, 2.5);
  EXPECT_EQ(d.info.env_steps, 1234);
  EXPECT_EQ(d.info.learner_entry_id, 3);
  // Empty weights still make one chunk.
  ASSERT_OK_AND_ASSIGN(d, DecodeParameters(Views(EncodeParameters(Info(), "", 10)), 10));
  EXPECT_EQ(d.weights, "");
}

TEST(ParametersTest, BrokenMessagesAreRefused) {
  const std::string weights(5000, 'w');
  std::vector<std::string> frames = EncodeParameters(Info(), weights, 2000);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_FALSE(DecodeParameters({}, 1 << 20).ok());
  EXPECT_FALSE(DecodeParameters(Views(frames), 4999).ok());  // over the limit
  std::vector<std::string> missing = {frames[0], frames[2]};
  EXPECT_FALSE(DecodeParameters(Views(missing), 1 << 20).ok());
  std::vector<std::string> swapped = {frames[0], frames[2], frames[1]};
  EXPECT_FALSE(DecodeParameters(Views(swapped), 1 << 20).ok());
  std::vector<std::string> garbage = frames;
  garbage[1] = "\xff\xff\xff";
  EXPECT_FALSE(DecodeParameters(Views(garbage), 1 << 20).ok());
  ParameterInfo other = Info();
  other.version = 8;
  std::vector<std::string> mixed = frames;
  mixed[2] = EncodeParameters(other, weights, 2000)[2];
  EXPECT_FALSE(DecodeParameters(Views(mixed), 1 << 20).ok());
  proto::Parameters p;
  ASSERT_TRUE(p.ParseFromString(frames[0]));
  p.set_protocol_version(99);
  std::vector<std::string> future = frames;
  future[0] = p.SerializeAsString();
  EXPECT_FALSE(DecodeParameters(Views(future), 1 << 20).ok());
}

}  // namespace
}  // namespace luxrl::trajectory
