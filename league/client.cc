#include "league/client.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "league/protocol.h"
#include "league/sha256.h"

namespace luxrl::league {
namespace {

void FillInfo(const CheckpointInfo& info,
              proto::RegisterCheckpointRequest& request) {
  request.set_player_id(info.player_id);
  request.set_policy_version(info.policy_version);
  request.set_env_steps(info.env_steps);
  request.set_config_hash(info.config_hash);
}

absl::Status MissingBody(std::string_view what) {
  return absl::InternalError(
      absl::StrCat("the server's reply has no ", std::string(what), " body"));
}

}  // namespace

absl::StatusOr<std::unique_ptr<LeagueClient>> LeagueClient::Connect(
    zmq::context_t& context, const ClientOptions& options) {
  net::DealerClient::Options dealer_options;
  dealer_options.endpoint = options.endpoint;
  dealer_options.timeout_ms = options.timeout_ms;
  dealer_options.max_reply_bytes = options.max_reply_bytes;
  dealer_options.curve = options.curve;
  ASSIGN_OR_RETURN(std::unique_ptr<net::DealerClient> dealer,
                   net::DealerClient::Create(context, dealer_options));
  return std::unique_ptr<LeagueClient>(
      new LeagueClient(options, std::move(dealer)));
}

absl::StatusOr<proto::LeagueReply> LeagueClient::Call(
    proto::LeagueRequest request) {
  const uint64_t request_id = next_request_id_++;
  request.set_version(kLeagueProtocolVersion);
  request.set_request_id(request_id);
  if (!options_.client_name.empty()) request.set_client(options_.client_name);
  ASSIGN_OR_RETURN(std::string bytes,
                   dealer_->Call(request.SerializeAsString()));
  proto::LeagueReply reply;
  absl::Status bad;
  if (!reply.ParseFromString(bytes)) {
    bad = absl::InternalError(absl::StrCat("reply of ", bytes.size(),
                                           " bytes from ", options_.endpoint,
                                           " is not a LeagueReply"));
  } else if (reply.request_id() != request_id &&
             !(reply.has_error() && reply.request_id() == 0)) {
    // Request id 0 is the server's rejection of a request it could not
    // parse; any other id is a reply out of step.
    bad = absl::InternalError(
        absl::StrCat("reply for request ", reply.request_id(),
                     " while waiting for request ", request_id));
  } else if (reply.version() != kLeagueProtocolVersion) {
    bad = absl::InternalError(absl::StrCat("reply has protocol version ",
                                           reply.version(), ", want ",
                                           kLeagueProtocolVersion));
  }
  if (!bad.ok()) {
    // Whatever else is queued on this connection is out of step too.
    if (absl::Status s = dealer_->Reconnect(); !s.ok()) return s;
    return bad;
  }
  if (reply.has_error()) return StatusFromProto(reply.error());
  return reply;
}

absl::StatusOr<proto::EntryMsg> LeagueClient::Register(
    const CheckpointInfo& info, std::string_view blob,
    std::optional<Rating> initial_rating) {
  proto::LeagueRequest request;
  proto::RegisterCheckpointRequest* body =
      request.mutable_register_checkpoint();
  FillInfo(info, *body);
  body->set_blob(std::string(blob));
  if (initial_rating.has_value()) {
    body->mutable_initial_rating()->set_mu(initial_rating->mu);
    body->mutable_initial_rating()->set_sigma(initial_rating->sigma);
  }
  ASSIGN_OR_RETURN(proto::LeagueReply reply, Call(std::move(request)));
  if (!reply.has_register_checkpoint()) return MissingBody("register");
  return reply.register_checkpoint().entry();
}

absl::StatusOr<proto::EntryMsg> LeagueClient::AddAnchor(
    const CheckpointInfo& info, std::string_view blob, const Rating& rating) {
  proto::LeagueRequest request;
  proto::RegisterCheckpointRequest* body =
      request.mutable_register_checkpoint();
  FillInfo(info, *body);
  body->set_blob(std::string(blob));
  body->set_anchor(true);
  body->mutable_anchor_rating()->set_mu(rating.mu);
  body->mutable_anchor_rating()->set_sigma(rating.sigma);
  ASSIGN_OR_RETURN(proto::LeagueReply reply, Call(std::move(request)));
  if (!reply.has_register_checkpoint()) return MissingBody("register");
  return reply.register_checkpoint().entry();
}

absl::StatusOr<std::vector<proto::SampledEntryMsg>> LeagueClient::Sample(
    const proto::SampleOpponentRequest& sample) {
  proto::LeagueRequest request;
  *request.mutable_sample_opponent() = sample;
  ASSIGN_OR_RETURN(proto::LeagueReply reply, Call(std::move(request)));
  if (!reply.has_sample_opponent()) return MissingBody("sample_opponent");
  const auto& opponents = reply.sample_opponent().opponents();
  return std::vector<proto::SampledEntryMsg>(opponents.begin(),
                                             opponents.end());
}

absl::StatusOr<std::vector<absl::Status>> LeagueClient::Report(
    const std::vector<league::Report>& reports) {
  proto::LeagueRequest request;
  for (const league::Report& report : reports) {
    proto::GameResultMsg* result =
        request.mutable_report_result()->add_results();
    result->set_a(report.a);
    result->set_b(report.b);
    result->set_outcome(OutcomeToProto(report.outcome));
  }
  ASSIGN_OR_RETURN(proto::LeagueReply reply, Call(std::move(request)));
  if (!reply.has_report_result()) return MissingBody("report_result");
  if (reply.report_result().results_size() !=
      static_cast<int>(reports.size())) {
    return absl::InternalError(absl::StrCat(
        "the server answered ", reply.report_result().results_size(),
        " results for ", reports.size(), " reports"));
  }
  std::vector<absl::Status> statuses;
  for (const proto::ErrorMsg& result : reply.report_result().results()) {
    statuses.push_back(StatusFromProto(result));
  }
  return statuses;
}

absl::StatusOr<std::string> LeagueClient::GetCheckpoint(int64_t id,
                                                        proto::EntryMsg* entry,
                                                        int64_t chunk_bytes) {
  std::string blob;
  proto::EntryMsg first_entry;
  int64_t total = -1;
  while (total < 0 || static_cast<int64_t>(blob.size()) < total) {
    proto::LeagueRequest request;
    request.mutable_get_checkpoint()->set_id(id);
    request.mutable_get_checkpoint()->set_offset(
        static_cast<int64_t>(blob.size()));
    request.mutable_get_checkpoint()->set_max_bytes(chunk_bytes);
    ASSIGN_OR_RETURN(proto::LeagueReply reply, Call(std::move(request)));
    if (!reply.has_get_checkpoint()) return MissingBody("get_checkpoint");
    const proto::GetCheckpointReply& chunk = reply.get_checkpoint();
    if (total < 0) {
      total = chunk.total_size();
      first_entry = chunk.entry();
      if (total < 0 || total != first_entry.blob_size()) {
        return absl::DataLossError(absl::StrCat(
            "checkpoint ", id, ": total size ", total,
            " differs from the entry's blob size ", first_entry.blob_size()));
      }
      blob.reserve(static_cast<size_t>(total));
    }
    if (chunk.offset() != static_cast<int64_t>(blob.size()) ||
        chunk.total_size() != total ||
        chunk.entry().blob_sha256() != first_entry.blob_sha256()) {
      return absl::DataLossError(absl::StrCat("checkpoint ", id,
                                              ": inconsistent chunk at offset ",
                                              chunk.offset()));
    }
    if (chunk.data().empty() && static_cast<int64_t>(blob.size()) < total) {
      return absl::DataLossError(absl::StrCat("checkpoint ", id,
                                              ": empty chunk at offset ",
                                              blob.size(), " of ", total));
    }
    blob += chunk.data();
  }
  if (static_cast<int64_t>(blob.size()) != total ||
      Sha256Hex(blob) != first_entry.blob_sha256()) {
    return absl::DataLossError(
        absl::StrCat("checkpoint ", id, ": downloaded ", blob.size(),
                     " bytes do not match the entry's size and SHA-256"));
  }
  if (entry != nullptr) *entry = first_entry;
  return blob;
}

absl::StatusOr<std::vector<proto::EntryMsg>> LeagueClient::ListPool() {
  proto::LeagueRequest request;
  request.mutable_list_pool();
  ASSIGN_OR_RETURN(proto::LeagueReply reply, Call(std::move(request)));
  if (!reply.has_list_pool()) return MissingBody("list_pool");
  const auto& entries = reply.list_pool().entries();
  return std::vector<proto::EntryMsg>(entries.begin(), entries.end());
}

absl::StatusOr<std::vector<proto::LeaderboardRow>> LeagueClient::Leaderboard(
    int32_t limit) {
  proto::LeagueRequest request;
  request.mutable_leaderboard()->set_limit(limit);
  ASSIGN_OR_RETURN(proto::LeagueReply reply, Call(std::move(request)));
  if (!reply.has_leaderboard()) return MissingBody("leaderboard");
  const auto& rows = reply.leaderboard().rows();
  return std::vector<proto::LeaderboardRow>(rows.begin(), rows.end());
}

absl::StatusOr<proto::StatsReply> LeagueClient::Stats(bool brief) {
  proto::LeagueRequest request;
  request.mutable_stats()->set_brief(brief);
  ASSIGN_OR_RETURN(proto::LeagueReply reply, Call(std::move(request)));
  if (!reply.has_stats()) return MissingBody("stats");
  return reply.stats();
}

}  // namespace luxrl::league
