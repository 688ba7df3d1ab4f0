#include "common/trajectory/parameters.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "common/trajectory/segment.h"
#include "common/util/check.h"

namespace luxrl::trajectory {

std::vector<std::string> EncodeParameters(const ParameterInfo& info,
                                          std::string_view weights,
                                          int64_t chunk_bytes) {
  LUXRL_CHECK(chunk_bytes > 0);
  const uint64_t total = weights.size();
  const uint64_t chunk = static_cast<uint64_t>(chunk_bytes);
  const uint32_t num_chunks =
      static_cast<uint32_t>(std::max<uint64_t>(1, (total + chunk - 1) / chunk));
  std::vector<std::string> frames;
  for (uint32_t i = 0; i < num_chunks; ++i) {
    proto::Parameters p;
    p.set_protocol_version(kTrajectoryProtocolVersion);
    p.set_run_id(info.run_id);
    p.set_version(info.version);
    p.set_model_fingerprint(info.model_fingerprint);
    p.set_chunk_index(i);
    p.set_num_chunks(num_chunks);
    p.set_total_bytes(total);
    const uint64_t offset = i * chunk;
    p.set_offset(offset);
    p.set_data(std::string(weights.substr(
        std::min<uint64_t>(offset, total),
        std::min<uint64_t>(chunk, total - std::min<uint64_t>(offset, total)))));
    p.set_value_norm_mean(info.value_norm_mean);
    p.set_value_norm_std(info.value_norm_std);
    p.set_env_steps(info.env_steps);
    p.set_learner_entry_id(info.learner_entry_id);
    p.set_eval_every_updates(info.eval_every_updates);
    p.set_learner_start(info.learner_start);
    frames.push_back(p.SerializeAsString());
  }
  return frames;
}

absl::StatusOr<DecodedParameters> DecodeParameters(
    const std::vector<std::string_view>& frames, uint64_t max_total_bytes) {
  if (frames.empty()) {
    return absl::InvalidArgumentError("parameters: no chunks");
  }
  DecodedParameters out;
  proto::Parameters first;
  for (size_t i = 0; i < frames.size(); ++i) {
    proto::Parameters p;
    if (!p.ParseFromArray(frames[i].data(), static_cast<int>(frames[i].size()))) {
      return absl::InvalidArgumentError(
          absl::StrCat("parameters: chunk ", i, " does not parse"));
    }
    if (p.protocol_version() != kTrajectoryProtocolVersion) {
      return absl::InvalidArgumentError(absl::StrCat(
          "parameters: protocol version ", p.protocol_version(),
          ", this build speaks ", kTrajectoryProtocolVersion));
    }
    if (i == 0) {
      first = p;
      if (p.num_chunks() != frames.size()) {
        return absl::InvalidArgumentError(
            absl::StrCat("parameters: ", frames.size(), " chunks of ",
                         p.num_chunks(), " announced"));
      }
      if (p.total_bytes() > max_total_bytes) {
        return absl::InvalidArgumentError(
            absl::StrCat("parameters: ", p.total_bytes(),
                         " bytes, more than the limit of ", max_total_bytes));
      }
      if (!(p.value_norm_std() > 0) || p.env_steps() < 0 || p.version() < 0) {
        return absl::InvalidArgumentError(
            "parameters: non-positive value_norm_std or negative counters");
      }
      out.weights.reserve(p.total_bytes());
    } else if (p.run_id() != first.run_id() || p.version() != first.version() ||
               p.num_chunks() != first.num_chunks() ||
               p.total_bytes() != first.total_bytes() ||
               p.model_fingerprint() != first.model_fingerprint()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "parameters: chunk ", i, " belongs to another version or run"));
    }
    if (p.chunk_index() != i || p.offset() != out.weights.size() ||
        p.data().size() > first.total_bytes() - out.weights.size()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "parameters: chunk ", i, " out of order or overlapping"));
    }
    out.weights += p.data();
  }
  if (out.weights.size() != first.total_bytes()) {
    return absl::InvalidArgumentError(
        absl::StrCat("parameters: ", out.weights.size(), " of ",
                     first.total_bytes(), " bytes"));
  }
  out.info.run_id = first.run_id();
  out.info.version = first.version();
  out.info.model_fingerprint = first.model_fingerprint();
  out.info.value_norm_mean = first.value_norm_mean();
  out.info.value_norm_std = first.value_norm_std();
  out.info.env_steps = first.env_steps();
  out.info.learner_entry_id = first.learner_entry_id();
  out.info.eval_every_updates = first.eval_every_updates();
  out.info.learner_start = first.learner_start();
  return out;
}

}  // namespace luxrl::trajectory
