#include "common/config/rendezvous.h"

#include <map>
#include <string>

#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::config {
namespace {

using ::luxrl::StatusIs;
using Env = std::map<std::string, std::string>;

absl::StatusOr<Rendezvous> Resolve(const Env& env,
                                   const RendezvousFlags& flags = {}) {
  return ResolveRendezvous(flags, [&](const char* name) -> std::optional<std::string> {
    auto it = env.find(name);
    if (it == env.end()) return std::nullopt;
    return it->second;
  });
}

TEST(RendezvousTest, DefaultsAreOneRankOnLoopback) {
  ASSERT_OK_AND_ASSIGN(Rendezvous r, Resolve({}));
  EXPECT_EQ(r.rank, 0);
  EXPECT_EQ(r.world_size, 1);
  EXPECT_EQ(r.master_addr, "127.0.0.1");
  EXPECT_EQ(r.master_port, 29500);
  EXPECT_EQ(r.source, "default");
}

TEST(RendezvousTest, TorchrunSlurmAndFlags) {
  ASSERT_OK_AND_ASSIGN(
      Rendezvous t,
      Resolve({{"RANK", "3"}, {"WORLD_SIZE", "4"}, {"LOCAL_RANK", "1"},
               {"MASTER_ADDR", "node7"}, {"MASTER_PORT", "1234"}}));
  EXPECT_EQ(t.rank, 3);
  EXPECT_EQ(t.world_size, 4);
  EXPECT_EQ(t.local_rank, 1);
  EXPECT_EQ(t.master_addr, "node7");
  EXPECT_EQ(t.master_port, 1234);
  EXPECT_EQ(t.source, "torchrun");

  ASSERT_OK_AND_ASSIGN(
      Rendezvous s,
      Resolve({{"SLURM_PROCID", "1"}, {"SLURM_NTASKS", "2"},
               {"SLURM_LOCALID", "1"}, {"SLURM_JOB_NODELIST", "gpu[03-04]"}}));
  EXPECT_EQ(s.rank, 1);
  EXPECT_EQ(s.world_size, 2);
  EXPECT_EQ(s.master_addr, "gpu03");
  EXPECT_EQ(s.source, "slurm");

  // torchrun under srun: torchrun's variables win; flags win over both.
  RendezvousFlags flags;
  flags.rank = 0;
  flags.master_addr = "10.0.0.1";
  ASSERT_OK_AND_ASSIGN(
      Rendezvous f,
      Resolve({{"RANK", "1"}, {"WORLD_SIZE", "2"}, {"SLURM_PROCID", "5"},
               {"SLURM_NTASKS", "8"}},
              flags));
  EXPECT_EQ(f.rank, 0);
  EXPECT_EQ(f.world_size, 2);
  EXPECT_EQ(f.master_addr, "10.0.0.1");
  EXPECT_EQ(f.source, "torchrun, flags");
}

TEST(RendezvousTest, BadValuesNameTheirSource) {
  EXPECT_FALSE(Resolve({{"RANK", "x"}, {"WORLD_SIZE", "2"}}).ok());
  EXPECT_FALSE(Resolve({{"RANK", "2"}, {"WORLD_SIZE", "2"}}).ok());
  EXPECT_FALSE(Resolve({{"RANK", "0"}, {"WORLD_SIZE", "0"}}).ok());
  EXPECT_FALSE(Resolve({{"MASTER_PORT", "70000"}}).ok());
  EXPECT_FALSE(Resolve({{"SLURM_PROCID", "0"}, {"SLURM_NTASKS", "1"},
                        {"SLURM_JOB_NODELIST", "gpu[1-"}})
                   .ok());
  absl::StatusOr<Rendezvous> r = Resolve({{"RANK", "5"}, {"WORLD_SIZE", "2"}});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("torchrun"), std::string::npos);
}

TEST(SlurmNodeListTest, ExpandsRangesListsAndPadding) {
  ASSERT_OK_AND_ASSIGN(std::vector<std::string> hosts,
                       ExpandSlurmNodeList("gpu[01-03,07],cpu5,n[9-10]x"));
  EXPECT_EQ(hosts, (std::vector<std::string>{"gpu01", "gpu02", "gpu03", "gpu07",
                                             "cpu5", "n9x", "n10x"}));
  ASSERT_OK_AND_ASSIGN(hosts, ExpandSlurmNodeList("localhost"));
  EXPECT_EQ(hosts, std::vector<std::string>{"localhost"});
  for (const char* bad : {"", "a,,b", "gpu[1-", "gpu]1[", "gpu[3-1]", "g[a-b]"}) {
    EXPECT_FALSE(ExpandSlurmNodeList(bad).ok()) << bad;
  }
}

// Port 0 lets rank 0 pick a free port (it tells the others); another rank
// must be given the real one.
TEST(RendezvousTest, PortZeroOnlyOnRankZero) {
  RendezvousFlags flags;
  flags.world_size = 2;
  flags.master_port = 0;
  flags.rank = 0;
  ASSERT_OK_AND_ASSIGN(Rendezvous r, Resolve({}, flags));
  EXPECT_EQ(r.master_port, 0);
  flags.rank = 1;
  EXPECT_THAT(Resolve({}, flags).status(),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       ::testing::HasSubstr("0 only on rank 0")));
}

}  // namespace
}  // namespace luxrl::config
