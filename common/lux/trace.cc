#include "common/lux/trace.h"

#include <zlib.h>

#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;

absl::StatusOr<int64_t> IntField(const Json& obj, const char* key,
                                 const std::string& where) {
  if (!obj.is_object() || !obj.contains(key) || !obj[key].is_number_integer()) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": missing integer field ", key));
  }
  return obj[key].get<int64_t>();
}

absl::StatusOr<std::array<int64_t, 2>> PlayerInts(const Json& obj,
                                                  const std::string& where) {
  std::array<int64_t, 2> out{};
  for (int p = 0; p < 2; ++p) {
    ASSIGN_OR_RETURN(out[p],
                     IntField(obj, p == 0 ? "player_0" : "player_1", where));
  }
  return out;
}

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
    if (n < 0) {
      int err = 0;
      std::string msg = gzerror(f, &err);
      gzclose(f);
      return absl::DataLossError(absl::StrCat(path, ": ", msg));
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
          absl::StrCat(path, ": line ", i + 1, " is not a JSON object"));
    }
    return j;
  };
  ASSIGN_OR_RETURN(trace.header, parse(0));
  if (trace.header.value("format", "") != "lux-s2-trace/1") {
    return absl::InvalidArgumentError(path + ": not a lux-s2-trace/1 file");
  }
  if (!trace.header.contains("env_cfg"))
    return absl::InvalidArgumentError(path + ": no env_cfg");
  ASSIGN_OR_RETURN(trace.config,
                   EnvConfigFromJson(trace.header["env_cfg"].dump()));
  ASSIGN_OR_RETURN(trace.seed,
                   IntField(trace.header, "seed", path + " header"));
  ASSIGN_OR_RETURN(Json first, parse(1));
  if (!first.contains("obs"))
    return absl::InvalidArgumentError(path + ": line 2 has no obs");
  trace.initial_obs = std::move(first["obs"]);
  for (size_t i = 2; i < lines.size(); ++i) {
    ASSIGN_OR_RETURN(Json line, parse(i));
    const std::string where = absl::StrCat(path, " line ", i + 1);
    TraceStep step;
    ASSIGN_OR_RETURN(int64_t t, IntField(line, "t", where));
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
                     PlayerInts(line["rewards"], where + " rewards"));
    for (int p = 0; p < 2; ++p) {
      const Json& d = line["dones"];
      const char* name = p == 0 ? "player_0" : "player_1";
      if (!d.is_object() || !d.contains(name) || !d[name].is_boolean()) {
        return absl::InvalidArgumentError(where + ": bad dones");
      }
      step.dones[p] = d[name].get<bool>();
    }
    trace.steps.push_back(std::move(step));
  }
  if (trace.header.contains("steps") &&
      trace.header["steps"].is_number_integer() &&
      trace.header["steps"].get<int64_t>() !=
          static_cast<int64_t>(trace.steps.size())) {
    return absl::DataLossError(
        absl::StrCat(path, ": header says ", trace.header["steps"].dump(),
                     " steps, file has ", trace.steps.size()));
  }
  return trace;
}

}  // namespace luxrl::lux
