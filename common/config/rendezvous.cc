#include "common/config/rendezvous.h"

#include <cstdlib>
#include <utility>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/util/strings.h"

namespace luxrl::config {
namespace {

// Splits at commas outside brackets.
std::vector<std::string_view> TopLevelItems(std::string_view list) {
  std::vector<std::string_view> items;
  int depth = 0;
  size_t start = 0;
  for (size_t i = 0; i < list.size(); ++i) {
    if (list[i] == '[') ++depth;
    if (list[i] == ']') --depth;
    if (list[i] == ',' && depth == 0) {
      items.push_back(list.substr(start, i - start));
      start = i + 1;
    }
  }
  items.push_back(list.substr(start));
  return items;
}

absl::Status BadList(std::string_view list, std::string_view why) {
  return absl::InvalidArgumentError(
      absl::StrCat("Slurm node list \"", util::Sv(list), "\": ", util::Sv(why)));
}

absl::StatusOr<int> ParseInt(std::string_view name, const std::string& value) {
  int v = 0;
  if (!absl::SimpleAtoi(value, &v)) {
    return absl::InvalidArgumentError(
        absl::StrCat(util::Sv(name), " must be an integer, got \"", value, "\""));
  }
  return v;
}

}  // namespace

absl::StatusOr<std::vector<std::string>> ExpandSlurmNodeList(
    std::string_view list) {
  std::vector<std::string> hosts;
  for (std::string_view item : TopLevelItems(list)) {
    if (item.empty()) return BadList(list, "empty host name");
    const size_t open = item.find('[');
    if (open == std::string_view::npos) {
      if (item.find(']') != std::string_view::npos) {
        return BadList(list, "unbalanced brackets");
      }
      hosts.emplace_back(item);
      continue;
    }
    const size_t close = item.find(']', open);
    if (close == std::string_view::npos || item.find('[', open + 1) < close) {
      return BadList(list, "unbalanced brackets");
    }
    const std::string_view prefix = item.substr(0, open);
    const std::string_view suffix = item.substr(close + 1);
    const std::string_view ranges = item.substr(open + 1, close - open - 1);
    for (std::string_view range : TopLevelItems(ranges)) {
      const size_t dash = range.find('-');
      const std::string_view lo_text = range.substr(0, dash);
      const std::string_view hi_text =
          dash == std::string_view::npos ? lo_text : range.substr(dash + 1);
      int64_t lo = 0, hi = 0;
      if (lo_text.empty() || hi_text.empty() ||
          !absl::SimpleAtoi(util::Sv(lo_text), &lo) || !absl::SimpleAtoi(util::Sv(hi_text), &hi) ||
          lo < 0 || hi < lo || hi - lo > 100000) {
        return BadList(list, absl::StrCat("bad range \"", util::Sv(range), "\""));
      }
      const size_t width = lo_text.size();
      for (int64_t n = lo; n <= hi; ++n) {
        std::string digits = absl::StrCat(n);
        if (digits.size() < width) {
          digits.insert(0, width - digits.size(), '0');
        }
        hosts.push_back(absl::StrCat(util::Sv(prefix), digits, util::Sv(suffix)));
      }
    }
  }
  if (hosts.empty()) return BadList(list, "no hosts");
  return hosts;
}

absl::StatusOr<Rendezvous> ResolveRendezvous(
    const RendezvousFlags& flags,
    const std::function<std::optional<std::string>(const char*)>& getenv) {
  Rendezvous r;
  r.source = "default";
  auto number = [&](const char* name, int* out) -> absl::Status {
    std::optional<std::string> v = getenv(name);
    if (!v.has_value()) return absl::OkStatus();
    absl::StatusOr<int> parsed = ParseInt(name, *v);
    if (!parsed.ok()) return parsed.status();
    *out = *parsed;
    return absl::OkStatus();
  };
  if (getenv("RANK").has_value() || getenv("WORLD_SIZE").has_value()) {
    r.source = "torchrun";
    if (absl::Status s = number("RANK", &r.rank); !s.ok()) return s;
    if (absl::Status s = number("WORLD_SIZE", &r.world_size); !s.ok()) return s;
    if (absl::Status s = number("LOCAL_RANK", &r.local_rank); !s.ok()) return s;
    if (std::optional<std::string> a = getenv("MASTER_ADDR")) r.master_addr = *a;
  } else if (getenv("SLURM_PROCID").has_value()) {
    r.source = "slurm";
    if (absl::Status s = number("SLURM_PROCID", &r.rank); !s.ok()) return s;
    if (absl::Status s = number("SLURM_NTASKS", &r.world_size); !s.ok()) {
      return s;
    }
    if (absl::Status s = number("SLURM_LOCALID", &r.local_rank); !s.ok()) {
      return s;
    }
    std::optional<std::string> list = getenv("SLURM_JOB_NODELIST");
    if (!list.has_value()) list = getenv("SLURM_NODELIST");
    if (std::optional<std::string> a = getenv("MASTER_ADDR")) {
      r.master_addr = *a;
    } else if (list.has_value()) {
      absl::StatusOr<std::vector<std::string>> hosts = ExpandSlurmNodeList(*list);
      if (!hosts.ok()) return hosts.status();
      r.master_addr = hosts->front();
    }
  }
  if (absl::Status s = number("MASTER_PORT", &r.master_port); !s.ok()) return s;
  const bool any_flag = flags.rank || flags.world_size || flags.local_rank ||
                        flags.master_port || flags.master_addr;
  if (flags.rank) r.rank = *flags.rank;
  if (flags.world_size) r.world_size = *flags.world_size;
  if (flags.local_rank) r.local_rank = *flags.local_rank;
  if (flags.master_port) r.master_port = *flags.master_port;
  if (flags.master_addr) r.master_addr = *flags.master_addr;
  if (any_flag) r.source += ", flags";
  if (r.world_size < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("world size must be >= 1, got ", r.world_size, " (",
                     r.source, ")"));
  }
  if (r.rank < 0 || r.rank >= r.world_size) {
    return absl::InvalidArgumentError(
        absl::StrCat("rank ", r.rank, " is outside [0, ", r.world_size, ") (",
                     r.source, ")"));
  }
  if (r.local_rank < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "local rank must be >= 0, got ", r.local_rank, " (", r.source, ")"));
  }
  // Port 0: rank 0 serves the store on any free port (and says which); the
  // other ranks must be told the real one.
  if (r.master_port < 0 || r.master_port > 65535 ||
      (r.master_port == 0 && r.rank != 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "master port must be in 1..65535 (0 only on rank 0: any free port), "
        "got ", r.master_port, " on rank ", r.rank, " (", r.source, ")"));
  }
  if (r.master_addr.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("empty master address (", r.source, ")"));
  }
  return r;
}

absl::StatusOr<Rendezvous> ResolveRendezvousFromEnvironment(
    const RendezvousFlags& flags) {
  return ResolveRendezvous(flags, [](const char* name) -> std::optional<std::string> {
    const char* v = std::getenv(name);
    if (v == nullptr) return std::nullopt;
    return std::string(v);
  });
}

}  // namespace luxrl::config
