// A policy version on the wire (proto::Parameters): the learner cuts the
// serialized weights into chunks, one ZeroMQ frame each, sent as one
// multipart message (so a receiver gets a whole version or nothing); the
// actor checks and joins them.
//
// Torch-free. Thread-safety: functions of their arguments.
#ifndef LUXRL_COMMON_TRAJECTORY_PARAMETERS_H_
#define LUXRL_COMMON_TRAJECTORY_PARAMETERS_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "proto/trajectory.pb.h"

namespace luxrl::trajectory {

// Everything of a version but its weights.
struct ParameterInfo {
  uint64_t run_id = 0;
  int64_t version = 0;
  std::string model_fingerprint;
  double value_norm_mean = 0, value_norm_std = 1;
  int64_t env_steps = 0;
  int64_t learner_entry_id = -1;
  int32_t eval_every_updates = 0;  // the learner's evaluation schedule
  uint64_t learner_start = 0;      // random per learner start
};

struct DecodedParameters {
  ParameterInfo info;
  std::string weights;  // nn::SerializeWeights bytes
};

// Serialized proto::Parameters chunks of at most chunk_bytes (> 0) of
// weights each; at least one chunk.
std::vector<std::string> EncodeParameters(const ParameterInfo& info,
                                          std::string_view weights,
                                          int64_t chunk_bytes);

// Joins the frames of one message. InvalidArgument naming the problem for
// a frame that does not parse, another protocol version, chunks that
// disagree (run, version, count, total) or are out of order, missing or
// overlapping, or a total above max_total_bytes.
absl::StatusOr<DecodedParameters> DecodeParameters(
    const std::vector<std::string_view>& frames, uint64_t max_total_bytes);

}  // namespace luxrl::trajectory

#endif  // LUXRL_COMMON_TRAJECTORY_PARAMETERS_H_
