// Where a learner rank finds its peers: rank, world size, local rank and the
// TCPStore's address, from torchrun's environment (MASTER_ADDR, MASTER_PORT,
// RANK, WORLD_SIZE, LOCAL_RANK) or Slurm's (SLURM_PROCID, SLURM_NTASKS,
// SLURM_LOCALID, the first host of SLURM_JOB_NODELIST / SLURM_NODELIST, with
// MASTER_PORT or a default port), flags overriding both. torchrun's
// variables win over Slurm's when both are set (torchrun under srun).
//
// Torch-free; a function of its inputs (the environment is passed in).
#ifndef LUXRL_COMMON_CONFIG_RENDEZVOUS_H_
#define LUXRL_COMMON_CONFIG_RENDEZVOUS_H_

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace luxrl::config {

struct Rendezvous {
  int rank = 0;
  int world_size = 1;
  int local_rank = 0;
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;  // torchrun's default
  std::string source;  // "default", "torchrun", "slurm" (+ ", flags")
};

// Values given on the command line; unset = from the environment.
struct RendezvousFlags {
  std::optional<int> rank, world_size, local_rank, master_port;
  std::optional<std::string> master_addr;
};

// `getenv` returns a variable's value or nullopt. InvalidArgument naming
// the variable or flag for a value that is not a number, a rank outside
// [0, world_size), a port outside 1..65535 (rank 0 may have 0: any free
// port), or a node list without hosts.
absl::StatusOr<Rendezvous> ResolveRendezvous(
    const RendezvousFlags& flags,
    const std::function<std::optional<std::string>(const char*)>& getenv);
// The same with the process's environment.
absl::StatusOr<Rendezvous> ResolveRendezvousFromEnvironment(
    const RendezvousFlags& flags);

// The hosts of a Slurm node list, in order: "gpu[01-03,07],cpu5" ->
// gpu01 gpu02 gpu03 gpu07 cpu5 (zero padding kept). InvalidArgument for
// unbalanced brackets, a bad range, or an empty list.
absl::StatusOr<std::vector<std::string>> ExpandSlurmNodeList(
    std::string_view list);

}  // namespace luxrl::config

#endif  // LUXRL_COMMON_CONFIG_RENDEZVOUS_H_
