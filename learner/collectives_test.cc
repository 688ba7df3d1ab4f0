#include "learner/collectives.h"

#include <chrono>
#include <future>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "common/util/status_macros.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "learner/testing/on_ranks.h"

namespace luxrl::learner {
namespace {

using testing::OnRanks;

TEST(CollectivesTest, TwoRanksAverageAndBroadcast) {
  for (const absl::StatusOr<bool>& s :
       OnRanks<bool>(2, [](int r, Collectives& c) -> absl::StatusOr<bool> {
         std::vector<torch::Tensor> grads = {torch::full({3}, float(r + 1)),
                                             torch::full({2, 2}, float(10 * r))};
         RETURN_IF_ERROR(c.AllReduceMean(grads));
         EXPECT_TRUE(torch::equal(grads[0], torch::full({3}, 1.5f)));
         EXPECT_TRUE(torch::equal(grads[1], torch::full({2, 2}, 5.0f)));
         std::vector<torch::Tensor> weights = {torch::full({4}, float(r + 7))};
         RETURN_IF_ERROR(c.Broadcast(weights));
         EXPECT_TRUE(torch::equal(weights[0], torch::full({4}, 7.0f)));
         return true;
       })) {
    EXPECT_OK(s.status());
  }
}

TEST(CollectivesTest, GatherAgreeAndShareValues) {
  for (const absl::StatusOr<bool>& s :
       OnRanks<bool>(2, [](int r, Collectives& c) -> absl::StatusOr<bool> {
         ASSIGN_OR_RETURN(std::vector<int64_t> all, c.AllGather(10 + r));
         EXPECT_THAT(all, ::testing::ElementsAre(10, 11));
         ASSIGN_OR_RETURN(int64_t agreed, c.AgreeOnCount(r == 0 ? 7 : 5));
         EXPECT_EQ(agreed, 5);
         // Values of any size and content (a checkpoint is megabytes).
         const std::string big(3 << 20, static_cast<char>(0xAB));
         if (r == 0) RETURN_IF_ERROR(c.SetShared("state", big + '\0' + "end"));
         ASSIGN_OR_RETURN(std::string got, c.GetShared("state"));
         EXPECT_EQ(got, big + '\0' + "end");
         std::vector<torch::Tensor> d = {
             torch::tensor({1.0 + r, 4.0}, torch::TensorOptions(torch::kDouble))};
         RETURN_IF_ERROR(c.AllReduceMean(d));
         EXPECT_EQ(d[0][0].item<double>(), 1.5);
         return true;
       })) {
    EXPECT_OK(s.status());
  }
}

// The watchdog of rank 0 sees rank 1's stop request, then notices that
// rank 1's heartbeat stopped, and names it.
TEST(CollectivesTest, WatchdogSeesAStopRequestAndALostPeer) {
  std::promise<void> rank0_done;
  std::shared_future<void> done = rank0_done.get_future().share();
  for (const absl::StatusOr<bool>& s : OnRanks<bool>(
           2, [&](int r, Collectives& c) -> absl::StatusOr<bool> {
             if (r == 1) {
               c.StartWatchdog(0.05, 30, [](Collectives::WatchdogEvent,
                                            const std::string&) {});
               c.RequestStop();
               // Beats until rank 0 has seen the request, then goes quiet.
               done.wait();
               c.StopWatchdog();
               return true;
             }
             std::mutex mu;
             std::promise<void> stop_seen;
             std::promise<std::string> lost;
             bool stop_set = false, lost_set = false;
             c.StartWatchdog(0.05, 1.0, [&](Collectives::WatchdogEvent e,
                                            const std::string& why) {
               std::lock_guard<std::mutex> lock(mu);
               if (e == Collectives::WatchdogEvent::kStopRequested &&
                   !stop_set) {
                 stop_set = true;
                 stop_seen.set_value();
               } else if (e == Collectives::WatchdogEvent::kPeerLost &&
                          !lost_set) {
                 lost_set = true;
                 lost.set_value(why);
               }
             });
             EXPECT_EQ(
                 stop_seen.get_future().wait_for(std::chrono::seconds(30)),
                 std::future_status::ready);
             rank0_done.set_value();  // rank 1 goes quiet
             std::future<std::string> verdict = lost.get_future();
             EXPECT_EQ(verdict.wait_for(std::chrono::seconds(30)),
                       std::future_status::ready);
             EXPECT_THAT(verdict.get(),
                         ::testing::HasSubstr("rank 1 sent no heartbeat"));
             c.StopWatchdog();
             return true;
           })) {
    EXPECT_OK(s.status());
  }
}

// A hung peer keeps its connections open, so a collective with it does not
// fail: rank 0's watchdog names the quiet rank, reports the collective that
// still runs after the grace as stuck (the learner's default ends the
// process), and later collectives fail at once with the verdict.
TEST(CollectivesTest, ACollectiveStuckWithAHungPeerIsReported) {
  std::promise<std::string> stuck;
  std::shared_future<std::string> reported = stuck.get_future().share();
  for (const absl::StatusOr<bool>& s : OnRanks<bool>(
           2, [&](int r, Collectives& c) -> absl::StatusOr<bool> {
             std::vector<torch::Tensor> t = {torch::full({2}, float(r))};
             if (r == 1) {
               // Hung: no heartbeat and no collective until rank 0 reported
               // its stuck one; then it joins that one, so both threads end.
               EXPECT_EQ(reported.wait_for(std::chrono::seconds(30)),
                         std::future_status::ready);
               RETURN_IF_ERROR(c.AllReduceMean(t));
               return true;
             }
             c.StartWatchdog(
                 0.05, 0.5,
                 [](Collectives::WatchdogEvent, const std::string&) {},
                 [&](const std::string& why) { stuck.set_value(why); });
             RETURN_IF_ERROR(c.AllReduceMean(t));  // returns once rank 1 joins
             EXPECT_THAT(reported.get(),
                         ::testing::HasSubstr("rank 1 sent no heartbeat"));
             EXPECT_THAT(c.AllReduceMean(t),
                         StatusIs(absl::StatusCode::kUnavailable,
                                  ::testing::HasSubstr(
                                      "c10d allreduce not started: rank 1 "
                                      "sent no heartbeat")));
             EXPECT_THAT(c.AllGather(1),
                         StatusIs(absl::StatusCode::kUnavailable,
                                  ::testing::HasSubstr("allgather not started")));
             c.StopWatchdog();
             return true;
           })) {
    EXPECT_OK(s.status());
  }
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
