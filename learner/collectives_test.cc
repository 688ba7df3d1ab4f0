#include "learner/collectives.h"

#include <future>
#include <memory>
#include <thread>
#include <vector>

#include "common/util/status_matchers.h"
#include "gtest/gtest.h"

namespace luxrl::learner {
namespace {

// Two ranks on threads of this process, rendezvous on a free loopback port.
TEST(CollectivesTest, TwoRanksAverageAndBroadcast) {
  std::promise<int> port;
  std::future<int> bound = port.get_future();
  auto rank = [&](int r) -> absl::Status {
    config::Rendezvous rv;
    rv.rank = r;
    rv.world_size = 2;
    rv.master_port = r == 0 ? 0 : bound.get();
    absl::StatusOr<std::unique_ptr<Collectives>> c = Collectives::Connect(
        rv, 20000, [&](int p) { port.set_value(p); });
    if (!c.ok()) return c.status();
    std::vector<torch::Tensor> grads = {torch::full({3}, float(r + 1)),
                                        torch::full({2, 2}, float(10 * r))};
    if (absl::Status s = (*c)->AllReduceMean(grads); !s.ok()) return s;
    EXPECT_TRUE(torch::equal(grads[0], torch::full({3}, 1.5f)));
    EXPECT_TRUE(torch::equal(grads[1], torch::full({2, 2}, 5.0f)));
    std::vector<torch::Tensor> weights = {torch::full({4}, float(r + 7))};
    if (absl::Status s = (*c)->Broadcast(weights); !s.ok()) return s;
    EXPECT_TRUE(torch::equal(weights[0], torch::full({4}, 7.0f)));
    return absl::OkStatus();
  };
  std::future<absl::Status> r0 = std::async(std::launch::async, rank, 0);
  std::future<absl::Status> r1 = std::async(std::launch::async, rank, 1);
  EXPECT_OK(r0.get());
  EXPECT_OK(r1.get());
}

TEST(CollectivesTest, OneRankNeedsNoPeers) {
  config::Rendezvous rv;
  rv.master_port = 0;
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<Collectives> c,
                       Collectives::Connect(rv, 5000));
  std::vector<torch::Tensor> t = {torch::ones({2})};
  ASSERT_OK(c->AllReduceMean(t));
  EXPECT_TRUE(torch::equal(t[0], torch::ones({2})));
}

TEST(CollectivesTest, AMissingPeerIsAnErrorNotAHang) {
  config::Rendezvous rv;
  rv.world_size = 2;  // rank 1 never comes
  rv.master_port = 0;
  absl::StatusOr<std::unique_ptr<Collectives>> c = Collectives::Connect(rv, 1500);
  EXPECT_FALSE(c.ok());
}

}  // namespace
}  // namespace luxrl::learner
