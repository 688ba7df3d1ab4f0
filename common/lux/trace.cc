#include "common/lux/trace.h"

#include <zlib.h>

#include <optional>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/lux/json_fields.h"
#include "common/util/status_macros.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;

// "PATH line N" (N from 1).
std::string LineOf(const std::string& path, size_t index) {
  return absl::StrCat(path, " line ", index + 1);
}

constexpr const char* kPlayers[2] = {"player_0", "player_1"};

// {"player_0": T, "player_1": T}, each read by `member`.
template <typename T>
absl::StatusOr<std::array<T, 2>> PlayerValues(
    const Json& obj, const JsonPlace& place,
    absl::StatusOr<T> (*member)(const Json&, const JsonPlace&, const char*)) {
  std::array<T, 2> out{};
  for (int p = 0; p < 2; ++p) {
    ASSIGN_OR_RETURN(out[p], member(obj, place, kPlayers[p]));
  }
  return out;
}

constexpr char kFormat[] = "lux-s2-trace/1";

}  // namespace

absl::StatusOr<std::vector<std::string>> ReadGzipLines(
    const std::string& path) {
  gzFile f = gzopen(path.c_str(), "rb");
  if (f == nullptr)
    return absl::NotFoundError(absl::StrCat("cannot open ", path));
  std::string data;
  char buf[1 << 16];
  while (true) {
    const int n = gzread(f, buf, sizeof(buf));
    // gzread returns what it could decompress and only then 0; a stream that
    // ends early (a file cut short, even at a line boundary) leaves
    // Z_BUF_ERROR behind, which only gzerror shows.
    int err = Z_OK;
    const char* message = n <= 0 ? gzerror(f, &err) : "";
    if (n < 0 || err != Z_OK) {
      // zlib's messages start with the path already.
      std::string text = message;
      if (absl::StartsWith(text, path + ": ")) text.erase(0, path.size() + 2);
      if (err == Z_BUF_ERROR) {
        text =
            absl::StrCat("truncated: the gzip stream ends early (", text, ")");
      }
      gzclose(f);
      return absl::DataLossError(absl::StrCat(path, ": ", text));
    }
    if (n == 0) break;
    data.append(buf, n);
  }
  gzclose(f);
  std::vector<std::string> lines;
  size_t start = 0;
  while (start < data.size()) {
    size_t end = data.find('\n', start);
    if (end == std::string::npos) end = data.size();
    if (end > start) lines.push_back(data.substr(start, end - start));
    start = end + 1;
  }
  return lines;
}

absl::StatusOr<Trace> ReadTrace(const std::string& path) {
  ASSIGN_OR_RETURN(std::vector<std::string> lines, ReadGzipLines(path));
  if (lines.size() < 2)
    return absl::DataLossError(path + ": fewer than 2 lines");
  Trace trace;
  trace.path = path;
  auto parse = [&](size_t i) -> absl::StatusOr<Json> {
    Json j = Json::parse(lines[i], nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded() || !j.is_object()) {
      return absl::DataLossError(
          absl::StrCat(LineOf(path, i), ": not a JSON object"));
    }
    return j;
  };
  ASSIGN_OR_RETURN(trace.header, parse(0));
  const JsonPlace header{LineOf(path, 0), ""};
  {
    const auto format = trace.header.find("format");
    if (format == trace.header.end()) {
      return absl::InvalidArgumentError(
          absl::StrCat(header.where, ": no format (not a ", kFormat, " file)"));
    }
    if (*format != kFormat) {
      return absl::InvalidArgumentError(
          absl::StrCat(header.where, ": format is ", ShortJson(*format),
                       ", not \"", kFormat, "\""));
    }
  }
  ASSIGN_OR_RETURN(const Json* env_cfg,
                   JsonMember(trace.header, header, "env_cfg"));
  if (absl::StatusOr<EnvConfig> config = EnvConfigFromJson(env_cfg->dump());
      config.ok()) {
    trace.config = *config;
  } else {
    return absl::Status(
        config.status().code(),
        absl::StrCat(header.where, ": ", config.status().message()));
  }
  ASSIGN_OR_RETURN(trace.seed, JsonIntMember(trace.header, header, "seed"));
  std::optional<int64_t> header_steps;
  if (trace.header.contains("steps")) {
    ASSIGN_OR_RETURN(header_steps,
                     JsonIntMember(trace.header, header, "steps"));
  }
  ASSIGN_OR_RETURN(Json first, parse(1));
  if (!first.contains("obs")) {
    return absl::InvalidArgumentError(LineOf(path, 1) + ": no obs");
  }
  trace.initial_obs = std::move(first["obs"]);
  for (size_t i = 2; i < lines.size(); ++i) {
    ASSIGN_OR_RETURN(Json line, parse(i));
    const std::string where = LineOf(path, i);
    TraceStep step;
    ASSIGN_OR_RETURN(int64_t t, JsonIntMember(line, {where, ""}, "t"));
    if (t != static_cast<int64_t>(i - 1)) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": t = ", t, ", expected ", i - 1));
    }
    step.t = static_cast<int>(t);
    if (!line.contains("actions") || !line.contains("obs") ||
        !line.contains("rewards") || !line.contains("dones")) {
      return absl::InvalidArgumentError(where +
                                        ": missing actions/obs/rewards/dones");
    }
    step.actions = std::move(line["actions"]);
    step.delta_obs = std::move(line["obs"]);
    ASSIGN_OR_RETURN(step.rewards,
                     PlayerValues<int64_t>(line["rewards"], {where, "rewards"},
                                           JsonIntMember));
    ASSIGN_OR_RETURN(
        step.dones,
        PlayerValues<bool>(line["dones"], {where, "dones"}, JsonBoolMember));
    trace.steps.push_back(std::move(step));
  }
  if (header_steps.has_value() &&
      *header_steps != static_cast<int64_t>(trace.steps.size())) {
    return absl::DataLossError(absl::StrCat(path, ": header says ",
                                            *header_steps, " steps, file has ",
                                            trace.steps.size()));
  }
  return trace;
}

}  // namespace luxrl::lux
