#include "learner/checkpoint.h"

#include <algorithm>
#include <map>
#include <utility>
#include <sstream>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/strip.h"
#include "common/util/crc32.h"
#include "common/util/file_system.h"
#include "common/util/status_macros.h"
#include "nlohmann/json.hpp"

namespace luxrl::learner {
namespace {

constexpr const char* kLatest = "LATEST";

std::string CheckpointName(int64_t update) {
  char name[32];
  std::snprintf(name, sizeof(name), "ckpt-%08lld",
                static_cast<long long>(update));
  return name;
}

absl::StatusOr<std::string> SerializeOptimizer(
    torch::optim::Optimizer& optimizer) {
  try {
    torch::serialize::OutputArchive archive;
    optimizer.save(archive);
    std::ostringstream out;
    archive.save_to(out);
    return out.str();
  } catch (const c10::Error& error) {
    return absl::InternalError(
        absl::StrCat("saving the optimizer: ", error.what_without_backtrace()));
  }
}

absl::Status DeserializeOptimizer(torch::optim::Optimizer& optimizer,
                                  const std::string& bytes,
                                  const std::string& path) {
  try {
    torch::serialize::InputArchive archive;
    std::istringstream in(bytes);
    archive.load_from(in);
    optimizer.load(archive);
    return absl::OkStatus();
  } catch (const c10::Error& error) {
    return absl::DataLossError(absl::StrCat("reading optimizer state ", path,
                                            ": ",
                                            error.what_without_backtrace()));
  }
}

std::string StateToJson(const TrainerState& state) {
  nlohmann::json j;
  j["format"] = "luxrl-trainer-state";
  j["version"] = 1;
  j["update"] = state.update;
  j["env_steps"] = state.env_steps;
  j["episodes"] = state.episodes;
  j["latest_snapshot_id"] = state.latest_snapshot_id;
  j["snapshots"] = state.snapshots;
  j["model_fingerprint"] = state.model_fingerprint;
  j["config_hash"] = state.config_hash;
  // Hex: JSON readers elsewhere lose integers above 2^53.
  j["run_id"] = absl::StrFormat("%016x", state.run_id);
  // Doubles round-trip exactly through nlohmann's shortest representation.
  j["value_norm"] = {{"mean", state.value_norm.mean},
                     {"mean_sq", state.value_norm.mean_sq},
                     {"debias", state.value_norm.debias}};
  return j.dump(2) + "\n";
}

absl::StatusOr<TrainerState> StateFromJson(const std::string& text,
                                           const std::string& path) {
  try {
    const nlohmann::json j = nlohmann::json::parse(text);
    if (j.at("format").get<std::string>() != "luxrl-trainer-state" ||
        j.at("version").get<int>() != 1) {
      return absl::DataLossError(
          absl::StrCat(path, " is not a version-1 luxrl trainer state"));
    }
    TrainerState state;
    state.update = j.at("update").get<int64_t>();
    state.env_steps = j.at("env_steps").get<int64_t>();
    state.episodes = j.at("episodes").get<int64_t>();
    state.latest_snapshot_id = j.at("latest_snapshot_id").get<int64_t>();
    state.snapshots = j.at("snapshots").get<int64_t>();
    state.model_fingerprint = j.at("model_fingerprint").get<std::string>();
    state.config_hash = j.at("config_hash").get<std::string>();
    // Absent in checkpoints of train_local runs before the learner existed.
    if (j.contains("run_id")) {
      const std::string hex = j.at("run_id").get<std::string>();
      if (hex.size() != 16 || !absl::SimpleHexAtoi(hex, &state.run_id)) {
        return absl::DataLossError(
            absl::StrCat(path, ": run_id \"", hex, "\" is not 16 hex digits"));
      }
    }
    // Absent in checkpoints written before value normalisation existed.
    if (j.contains("value_norm")) {
      const nlohmann::json& v = j.at("value_norm");
      state.value_norm.mean = v.at("mean").get<double>();
      state.value_norm.mean_sq = v.at("mean_sq").get<double>();
      state.value_norm.debias = v.at("debias").get<double>();
      if (absl::Status s = ValueNormalizer::ValidateMoments(state.value_norm);
          !s.ok()) {
        return absl::DataLossError(absl::StrCat(path, ": ", s.message()));
      }
    }
    if (state.update < 0 || state.env_steps < 0 || state.episodes < 0) {
      return absl::DataLossError(absl::StrCat(path, ": negative counters"));
    }
    return state;
  } catch (const nlohmann::json::exception& error) {
    return absl::DataLossError(
        absl::StrCat("reading trainer state ", path, ": ", error.what()));
  }
}

constexpr const char* kManifest = "MANIFEST";
constexpr const char* kCheckpointFiles[] = {"model.pt", "optimizer.pt",
                                            "state.json"};

// {"format", "version", "files": {name: {"size", "crc32"}}}.
std::string ManifestJson(const std::vector<std::pair<std::string,
                                                     const std::string*>>&
                             files) {
  nlohmann::json j;
  j["format"] = "luxrl-checkpoint-manifest";
  j["version"] = 1;
  for (const auto& [name, data] : files) {
    j["files"][name] = {{"size", data->size()},
                        {"crc32", util::Crc32(*data)}};
  }
  return j.dump(2) + "\n";
}

// The checkpoint's files, each checked against the MANIFEST; DataLoss naming
// the first mismatch.
absl::StatusOr<std::map<std::string, std::string>> ReadVerifiedFiles(
    util::FileSystem* files, const std::string& path) {
  absl::StatusOr<std::string> manifest_text =
      files->ReadFile(path + "/" + kManifest);
  if (!manifest_text.ok()) {
    return absl::DataLossError(absl::StrCat(
        "no readable ", kManifest, " (", manifest_text.status().message(),
        ")"));
  }
  nlohmann::json manifest =
      nlohmann::json::parse(*manifest_text, nullptr, /*allow_exceptions=*/false);
  if (manifest.is_discarded() || !manifest.is_object() ||
      manifest.value("format", nlohmann::json()) !=
          "luxrl-checkpoint-manifest" ||
      manifest.value("version", nlohmann::json()) != 1 ||
      !manifest.contains("files") || !manifest["files"].is_object()) {
    return absl::DataLossError(
        absl::StrCat(kManifest, " is not a version-1 checkpoint manifest"));
  }
  std::map<std::string, std::string> contents;
  for (const char* name : kCheckpointFiles) {
    const nlohmann::json& entry = manifest["files"].value(name, nlohmann::json());
    if (!entry.is_object() || !entry.contains("size") ||
        !entry["size"].is_number_unsigned() || !entry.contains("crc32") ||
        !entry["crc32"].is_number_unsigned()) {
      return absl::DataLossError(
          absl::StrCat(kManifest, " has no valid entry for ", name));
    }
    ASSIGN_OR_RETURN(std::string data, files->ReadFile(path + "/" + name));
    const uint64_t size = entry["size"].get<uint64_t>();
    const uint64_t crc = entry["crc32"].get<uint64_t>();
    if (data.size() != size) {
      return absl::DataLossError(absl::StrCat(name, " has ", data.size(),
                                              " bytes, the manifest says ",
                                              size));
    }
    if (util::Crc32(data) != crc) {
      return absl::DataLossError(
          absl::StrCat(name, " does not match its checksum (damaged or "
                             "edited)"));
    }
    contents.emplace(name, std::move(data));
  }
  return contents;
}

}  // namespace

bool TrainerState::operator==(const TrainerState& o) const {
  return update == o.update && env_steps == o.env_steps &&
         episodes == o.episodes && latest_snapshot_id == o.latest_snapshot_id &&
         snapshots == o.snapshots && model_fingerprint == o.model_fingerprint &&
         config_hash == o.config_hash && run_id == o.run_id &&
         value_norm.mean == o.value_norm.mean &&
         value_norm.mean_sq == o.value_norm.mean_sq &&
         value_norm.debias == o.value_norm.debias;
}

absl::Status WriteCheckpoint(const std::string& dir, nn::PolicyNet& net,
                             torch::optim::Optimizer& optimizer,
                             const TrainerState& state, int keep,
                             util::FileSystem* file_system) {
  util::FileSystem* files =
      file_system != nullptr ? file_system : util::PosixFileSystem();
  RETURN_IF_ERROR(files->CreateDir(dir));
  const std::string name = CheckpointName(state.update);
  const std::string final_path = dir + "/" + name;
  const std::string temp_path = final_path + ".tmp";
  files->DeleteRecursively(temp_path).IgnoreError();
  RETURN_IF_ERROR(files->CreateDir(temp_path));
  ASSIGN_OR_RETURN(std::string optimizer_bytes, SerializeOptimizer(optimizer));
  const std::string model_bytes = nn::SerializeWeights(net);
  const std::string state_text = StateToJson(state);
  // Each file is written with fsync; the folder rename publishes them.
  RETURN_IF_ERROR(files->WriteFileAtomic(temp_path + "/model.pt", model_bytes));
  RETURN_IF_ERROR(
      files->WriteFileAtomic(temp_path + "/optimizer.pt", optimizer_bytes));
  RETURN_IF_ERROR(
      files->WriteFileAtomic(temp_path + "/state.json", state_text));
  RETURN_IF_ERROR(files->WriteFileAtomic(
      temp_path + "/" + kManifest,
      ManifestJson({{"model.pt", &model_bytes},
                    {"optimizer.pt", &optimizer_bytes},
                    {"state.json", &state_text}})));
  files->DeleteRecursively(final_path).IgnoreError();
  if (absl::Status renamed = files->Rename(temp_path, final_path);
      !renamed.ok()) {
    return absl::Status(renamed.code(),
                        absl::StrCat("renaming ", temp_path, " to ",
                                     final_path, ": ", renamed.message()));
  }
  RETURN_IF_ERROR(files->WriteFileAtomic(dir + "/" + kLatest, name + "\n"));

  // Older checkpoints beyond `keep`.
  ASSIGN_OR_RETURN(std::vector<std::string> names, files->List(dir));
  std::vector<std::string> checkpoints;
  for (const std::string& n : names) {
    if (absl::StartsWith(n, "ckpt-") && !absl::EndsWith(n, ".tmp")) {
      checkpoints.push_back(n);
    }
  }
  std::sort(checkpoints.begin(), checkpoints.end());
  const int excess = static_cast<int>(checkpoints.size()) - std::max(1, keep);
  for (int i = 0; i < excess; ++i) {
    if (checkpoints[i] == name) continue;
    files->DeleteRecursively(dir + "/" + checkpoints[i]).IgnoreError();
  }
  return absl::OkStatus();
}

bool HasCheckpoint(const std::string& dir, util::FileSystem* file_system) {
  util::FileSystem* files =
      file_system != nullptr ? file_system : util::PosixFileSystem();
  if (files->FileSize(dir + "/" + kLatest).ok()) return true;
  absl::StatusOr<std::vector<std::string>> names = files->List(dir);
  if (!names.ok()) return false;
  return std::any_of(names->begin(), names->end(), [](const std::string& n) {
    return absl::StartsWith(n, "ckpt-") && !absl::EndsWith(n, ".tmp");
  });
}

absl::StatusOr<LoadedCheckpoint> ReadLatestCheckpoint(
    const std::string& dir, nn::PolicyNet& net,
    torch::optim::Optimizer& optimizer, const std::string& expected_fingerprint,
    util::FileSystem* file_system) {
  util::FileSystem* files =
      file_system != nullptr ? file_system : util::PosixFileSystem();
  // Candidates: the one LATEST names, then every ckpt-* folder newest first.
  std::vector<std::string> candidates;
  LoadedCheckpoint loaded;
  absl::StatusOr<std::string> latest = files->ReadFile(dir + "/" + kLatest);
  if (latest.ok()) {
    const std::string name(absl::StripAsciiWhitespace(*latest));
    if (absl::StartsWith(name, "ckpt-") &&
        name.find('/') == std::string::npos) {
      candidates.push_back(name);
    } else {
      loaded.skipped.push_back(
          absl::StrCat(kLatest, " names \"", name, "\", not a checkpoint"));
    }
  } else {
    loaded.skipped.push_back(
        absl::StrCat(kLatest, ": ", latest.status().message()));
  }
  absl::StatusOr<std::vector<std::string>> names = files->List(dir);
  if (names.ok()) {
    std::vector<std::string> folders;
    for (const std::string& n : *names) {
      if (absl::StartsWith(n, "ckpt-") && !absl::EndsWith(n, ".tmp")) {
        folders.push_back(n);
      }
    }
    std::sort(folders.rbegin(), folders.rend());
    for (const std::string& n : folders) {
      if (candidates.empty() || n != candidates.front()) {
        candidates.push_back(n);
      }
    }
  }
  if (candidates.empty()) {
    return absl::NotFoundError(absl::StrCat(
        "no checkpoint in ", dir, " (no ", kLatest, " file, no ckpt-* folder)"));
  }
  for (const std::string& name : candidates) {
    const std::string path = dir + "/" + name;
    absl::StatusOr<std::map<std::string, std::string>> contents =
        ReadVerifiedFiles(files, path);
    absl::StatusOr<TrainerState> state =
        contents.ok() ? StateFromJson(contents->at("state.json"),
                                      path + "/state.json")
                      : absl::StatusOr<TrainerState>(contents.status());
    if (!state.ok()) {
      loaded.skipped.push_back(
          absl::StrCat(path, ": ", state.status().message()));
      continue;
    }
    if (state->model_fingerprint != expected_fingerprint) {
      return absl::FailedPreconditionError(absl::StrCat(
          "checkpoint ", path, " holds another model: it was trained with\n  ",
          state->model_fingerprint, "\nbut the config asks for\n  ",
          expected_fingerprint));
    }
    RETURN_IF_ERROR(nn::DeserializeWeights(net, contents->at("model.pt")));
    RETURN_IF_ERROR(DeserializeOptimizer(
        optimizer, contents->at("optimizer.pt"), path + "/optimizer.pt"));
    loaded.state = *std::move(state);
    loaded.path = path;
    return loaded;
  }
  return absl::DataLossError(absl::StrCat("no intact checkpoint in ", dir,
                                          ":\n  ",
                                          absl::StrJoin(loaded.skipped, "\n  ")));
}

namespace {
constexpr absl::string_view kBytesMagic = "luxrl-checkpoint-bytes-1\n";
}  // namespace

absl::StatusOr<std::string> EncodeCheckpointBytes(
    nn::PolicyNet& net, torch::optim::Optimizer& optimizer,
    const TrainerState& state) {
  ASSIGN_OR_RETURN(std::string optimizer_bytes, SerializeOptimizer(optimizer));
  const std::string model_bytes = nn::SerializeWeights(net);
  const std::string state_text = StateToJson(state);
  // The manifest first (its own length in a fixed-width header), then the
  // files in kCheckpointFiles order.
  const std::string manifest =
      ManifestJson({{"model.pt", &model_bytes},
                    {"optimizer.pt", &optimizer_bytes},
                    {"state.json", &state_text}});
  return absl::StrCat(kBytesMagic, absl::StrFormat("%016x", manifest.size()),
                      manifest, model_bytes, optimizer_bytes, state_text);
}

absl::StatusOr<TrainerState> DecodeCheckpointBytes(
    const std::string& bytes, nn::PolicyNet& net,
    torch::optim::Optimizer& optimizer,
    const std::string& expected_fingerprint) {
  const absl::string_view all(bytes);
  uint64_t manifest_size = 0;
  if (!absl::StartsWith(all, kBytesMagic) ||
      all.size() < kBytesMagic.size() + 16 ||
      !absl::SimpleHexAtoi(
          std::string(all.substr(kBytesMagic.size(), 16)), &manifest_size) ||
      manifest_size > all.size() - kBytesMagic.size() - 16) {
    return absl::DataLossError("checkpoint bytes: no valid header");
  }
  size_t offset = kBytesMagic.size() + 16;
  const nlohmann::json manifest = nlohmann::json::parse(
      std::string(all.substr(offset, manifest_size)), nullptr,
      /*allow_exceptions=*/false);
  offset += manifest_size;
  if (manifest.is_discarded() || !manifest.contains("files") ||
      !manifest["files"].is_object()) {
    return absl::DataLossError("checkpoint bytes: no valid manifest");
  }
  std::map<std::string, std::string> contents;
  for (const char* name : kCheckpointFiles) {
    const nlohmann::json& entry =
        manifest["files"].value(name, nlohmann::json());
    if (!entry.is_object() || !entry.value("size", nlohmann::json()).is_number_unsigned() ||
        !entry.value("crc32", nlohmann::json()).is_number_unsigned()) {
      return absl::DataLossError(
          absl::StrCat("checkpoint bytes: no manifest entry for ", name));
    }
    const uint64_t size = entry["size"].get<uint64_t>();
    if (size > all.size() - offset) {
      return absl::DataLossError(
          absl::StrCat("checkpoint bytes: ", name, " is truncated"));
    }
    std::string data(all.substr(offset, size));
    offset += size;
    if (util::Crc32(data) != entry["crc32"].get<uint64_t>()) {
      return absl::DataLossError(
          absl::StrCat("checkpoint bytes: ", name, " fails its checksum"));
    }
    contents.emplace(name, std::move(data));
  }
  if (offset != all.size()) {
    return absl::DataLossError("checkpoint bytes: trailing data");
  }
  ASSIGN_OR_RETURN(TrainerState state,
                   StateFromJson(contents.at("state.json"), "state.json"));
  if (state.model_fingerprint != expected_fingerprint) {
    return absl::FailedPreconditionError(absl::StrCat(
        "the checkpoint holds another model: it was trained with\n  ",
        state.model_fingerprint, "\nbut the config asks for\n  ",
        expected_fingerprint));
  }
  RETURN_IF_ERROR(nn::DeserializeWeights(net, contents.at("model.pt")));
  RETURN_IF_ERROR(DeserializeOptimizer(optimizer, contents.at("optimizer.pt"),
                                       "optimizer.pt"));
  return state;
}

}  // namespace luxrl::learner
