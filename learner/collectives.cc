#include "learner/collectives.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <string>
#include <thread>
#include <utility>

#define USE_C10D_GLOO 1
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/clock.h"
#include "common/util/status_macros.h"
#include "torch/csrc/distributed/c10d/ProcessGroupGloo.hpp"
#include "torch/csrc/distributed/c10d/TCPStore.hpp"

namespace luxrl::learner {
namespace {

std::string ErrorText(const std::exception& e) {
  if (const auto* c10 = dynamic_cast<const c10::Error*>(&e)) {
    return c10->what_without_backtrace();
  }
  return e.what();
}

absl::Status C10dError(const std::string& what, const std::exception& e) {
  // c10d reports timeouts and lost peers alike as c10::Error text.
  return absl::UnavailableError(
      absl::StrCat("c10d ", what, ": ", ErrorText(e)));
}

constexpr const char* kSharedPrefix = "luxrl/shared/";
constexpr const char* kHeartbeatPrefix = "luxrl/heartbeat/";
constexpr const char* kStopKey = "luxrl/stop";

std::vector<uint8_t> Bytes(const std::string& s) {
  return std::vector<uint8_t>(s.begin(), s.end());
}

}  // namespace

struct Collectives::Impl {
  config::Rendezvous rendezvous;
  std::chrono::milliseconds timeout{0};
  c10::intrusive_ptr<c10d::TCPStore> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;

  std::thread watchdog;
  std::mutex watchdog_mu;
  std::condition_variable watchdog_cv;
  bool watchdog_stop = false;
  std::atomic<bool> stop_wanted{false};

  // The watchdog's verdict on a lost peer (empty: none yet); collectives
  // after it fail at once.
  std::mutex verdict_mu;
  std::string verdict;  // guarded by verdict_mu
  std::atomic<int> collectives_running{0};

  void Watch(
      double interval, double peer_timeout,
      const std::function<void(WatchdogEvent, const std::string&)>& on_event,
      const std::function<void(const std::string&)>& on_stuck);
  // Once the peer is lost: waits until no collective runs, or calls
  // `on_stuck` when one still runs after `grace` seconds.
  void AwaitCollectives(
      double grace, const std::string& why,
      const std::function<void(const std::string&)>& on_stuck);

  // A collective call: counted as running while the scope lives (the watchdog
  // waits for it), and counted before the verdict is read, so that either the
  // call sees the verdict or the watchdog sees the call running.
  class Scope {
   public:
    Scope(Impl& impl, const char* what) : running_(impl.collectives_running) {
      running_.fetch_add(1);
      std::lock_guard<std::mutex> lock(impl.verdict_mu);
      if (!impl.verdict.empty()) {
        verdict_ = absl::UnavailableError(
            absl::StrCat("c10d ", what, " not started: ", impl.verdict));
      }
    }
    ~Scope() { running_.fetch_sub(1); }
    Scope(const Scope&) = delete;
    Scope& operator=(const Scope&) = delete;

    // Unavailable with the verdict when a peer was lost, else OK.
    const absl::Status& verdict() const { return verdict_; }

   private:
    std::atomic<int>& running_;
    absl::Status verdict_;
  };
};

Collectives::Collectives(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Collectives::~Collectives() { StopWatchdog(); }

absl::StatusOr<std::unique_ptr<Collectives>> Collectives::Connect(
    const config::Rendezvous& rendezvous, int timeout_ms,
    const std::function<void(int port)>& on_store_bound) {
  if (timeout_ms <= 0) {
    return absl::InvalidArgumentError("collectives: timeout must be > 0 ms");
  }
  auto impl = std::make_unique<Impl>();
  impl->rendezvous = rendezvous;
  impl->timeout = std::chrono::milliseconds(timeout_ms);
  try {
    c10d::TCPStoreOptions options;
    options.port = static_cast<uint16_t>(rendezvous.master_port);
    options.isServer = rendezvous.rank == 0;
    options.numWorkers = rendezvous.world_size;
    options.waitWorkers = false;
    options.timeout = impl->timeout;
    impl->store = c10::make_intrusive<c10d::TCPStore>(rendezvous.master_addr,
                                                      options);
    if (rendezvous.rank == 0 && on_store_bound) {
      on_store_bound(impl->store->getPort());
    }
    auto group_options = c10d::ProcessGroupGloo::Options::create();
    group_options->timeout = impl->timeout;
    group_options->devices.push_back(
        c10d::ProcessGroupGloo::createDefaultDevice());
    impl->group = c10::make_intrusive<c10d::ProcessGroupGloo>(
        impl->store, rendezvous.rank, rendezvous.world_size, group_options);
  } catch (const std::exception& e) {
    return C10dError(absl::StrCat("rendezvous at ", rendezvous.master_addr, ":",
                                  rendezvous.master_port, " as rank ",
                                  rendezvous.rank, " of ",
                                  rendezvous.world_size),
                     e);
  }
  return std::unique_ptr<Collectives>(new Collectives(std::move(impl)));
}

int Collectives::rank() const { return impl_->rendezvous.rank; }
int Collectives::world_size() const { return impl_->rendezvous.world_size; }
int Collectives::store_port() const { return impl_->store->getPort(); }

absl::Status Collectives::AllReduceMean(std::vector<torch::Tensor>& tensors) {
  if (world_size() == 1 || tensors.empty()) return absl::OkStatus();
  // One flat host buffer, one collective: Gloo takes one tensor per rank per
  // call and a call's latency dominates small tensors.
  std::vector<torch::Tensor> flat_parts;
  flat_parts.reserve(tensors.size());
  for (const torch::Tensor& t : tensors) {
    flat_parts.push_back(t.detach().reshape({-1}).to(torch::kCPU));
  }
  std::vector<torch::Tensor> buffer = {torch::cat(flat_parts)};
  Impl::Scope scope(*impl_, "allreduce");
  RETURN_IF_ERROR(scope.verdict());
  try {
    impl_->group->allreduce(buffer)->wait();
  } catch (const std::exception& e) {
    return C10dError("allreduce", e);
  }
  buffer[0].div_(world_size());
  int64_t offset = 0;
  for (torch::Tensor& t : tensors) {
    const int64_t n = t.numel();
    t.detach().copy_(buffer[0].slice(0, offset, offset + n).view_as(t));
    offset += n;
  }
  return absl::OkStatus();
}

absl::Status Collectives::Broadcast(std::vector<torch::Tensor>& tensors) {
  if (world_size() == 1 || tensors.empty()) return absl::OkStatus();
  Impl::Scope scope(*impl_, "broadcast");
  RETURN_IF_ERROR(scope.verdict());
  try {
    // One tensor per call: Gloo's broadcast takes a single input per rank.
    for (torch::Tensor& t : tensors) {
      std::vector<torch::Tensor> one = {t.detach().to(torch::kCPU)};
      impl_->group->broadcast(one)->wait();
      if (!t.is_cpu()) t.detach().copy_(one[0]);
    }
  } catch (const std::exception& e) {
    return C10dError("broadcast", e);
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<int64_t>> Collectives::AllGather(int64_t value) {
  if (world_size() == 1) return std::vector<int64_t>{value};
  std::vector<torch::Tensor> input = {
      torch::tensor({value}, torch::TensorOptions(torch::kLong))};
  std::vector<std::vector<torch::Tensor>> output(1);
  for (int r = 0; r < world_size(); ++r) {
    output[0].push_back(torch::empty({1}, torch::TensorOptions(torch::kLong)));
  }
  Impl::Scope scope(*impl_, "allgather");
  RETURN_IF_ERROR(scope.verdict());
  try {
    impl_->group->allgather(output, input)->wait();
  } catch (const std::exception& e) {
    return C10dError("allgather", e);
  }
  std::vector<int64_t> values;
  for (const torch::Tensor& t : output[0]) values.push_back(t.item<int64_t>());
  return values;
}

absl::StatusOr<int64_t> Collectives::AgreeOnCount(int64_t count) {
  absl::StatusOr<std::vector<int64_t>> counts = AllGather(count);
  if (!counts.ok()) return counts.status();
  return *std::min_element(counts->begin(), counts->end());
}

absl::Status Collectives::SetShared(const std::string& key,
                                    const std::string& value) {
  try {
    impl_->store->set(kSharedPrefix + key, Bytes(value));
  } catch (const std::exception& e) {
    return C10dError(absl::StrCat("store set ", key), e);
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> Collectives::GetShared(const std::string& key) {
  try {
    const std::vector<uint8_t> v = impl_->store->get(kSharedPrefix + key);
    return std::string(v.begin(), v.end());
  } catch (const std::exception& e) {
    return C10dError(absl::StrCat("store get ", key), e);
  }
}

void Collectives::RequestStop() { impl_->stop_wanted.store(true); }

void Collectives::StartWatchdog(
    double interval_seconds, double peer_timeout_seconds,
    std::function<void(WatchdogEvent, const std::string&)> on_event,
    std::function<void(const std::string&)> on_stuck) {
  if (impl_->watchdog.joinable() || world_size() == 1) return;
  if (!on_stuck) {
    on_stuck = [rank = rank(), peer_timeout_seconds](const std::string& why) {
      std::fprintf(stderr,
                   "collectives (rank %d): %s; a collective with it did not "
                   "return within %g s more (Gloo cannot cancel one): exiting "
                   "with code 1\n",
                   rank, why.c_str(), peer_timeout_seconds);
      std::fflush(stdout);
      std::fflush(stderr);
      std::_Exit(1);
    };
  }
  impl_->watchdog = std::thread([this, interval_seconds, peer_timeout_seconds,
                                 on_event = std::move(on_event),
                                 on_stuck = std::move(on_stuck)] {
    impl_->Watch(interval_seconds, peer_timeout_seconds, on_event, on_stuck);
  });
}

void Collectives::StopWatchdog() {
  {
    std::lock_guard<std::mutex> lock(impl_->watchdog_mu);
    impl_->watchdog_stop = true;
  }
  impl_->watchdog_cv.notify_all();
  if (impl_->watchdog.joinable()) impl_->watchdog.join();
}

void Collectives::Impl::AwaitCollectives(
    double grace, const std::string& why,
    const std::function<void(const std::string&)>& on_stuck) {
  const auto until =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(grace);
  std::unique_lock<std::mutex> lock(watchdog_mu);
  while (collectives_running.load() > 0) {
    if (std::chrono::steady_clock::now() >= until) {
      lock.unlock();
      on_stuck(why);
      return;
    }
    // A collective that ends does not signal: poll it.
    if (watchdog_cv.wait_for(lock, std::chrono::milliseconds(50),
                             [this] { return watchdog_stop; })) {
      return;
    }
  }
}

void Collectives::Impl::Watch(
    double interval, double peer_timeout,
    const std::function<void(WatchdogEvent, const std::string&)>& on_event,
    const std::function<void(const std::string&)>& on_stuck) {
  const int world = rendezvous.world_size;
  const std::string store_address =
      absl::StrCat(rendezvous.master_addr, ":", store->getPort());
  // Its own connection: the update thread may sit in a long store wait.
  c10::intrusive_ptr<c10d::TCPStore> client;
  std::vector<int64_t> last_count(world, -1);
  std::vector<double> last_change(world, util::MonotonicSeconds());
  bool stop_posted = false, stop_seen = false;
  auto lost = [&](const std::string& why) {
    {
      std::lock_guard<std::mutex> lock(verdict_mu);
      verdict = why;
    }
    on_event(WatchdogEvent::kPeerLost, why);
    AwaitCollectives(peer_timeout, why, on_stuck);
  };
  while (true) {
    {
      std::unique_lock<std::mutex> lock(watchdog_mu);
      if (watchdog_cv.wait_for(
              lock, std::chrono::duration<double>(interval),
              [this] { return watchdog_stop; })) {
        return;
      }
    }
    try {
      if (client == nullptr) {
        c10d::TCPStoreOptions options;
        options.port = store->getPort();
        options.isServer = false;
        options.numWorkers = world;
        options.waitWorkers = false;
        // Whole seconds at least: c10d's connect gives up at once on a
        // timeout under one second ("timed out after 0s").
        options.timeout = std::chrono::milliseconds(static_cast<int64_t>(
            1000 * std::max({peer_timeout, interval, 1.0})));
        client = c10::make_intrusive<c10d::TCPStore>(rendezvous.master_addr,
                                                     options);
      }
      client->add(absl::StrCat(kHeartbeatPrefix, rendezvous.rank), 1);
      if (stop_wanted.load() && !stop_posted) {
        client->set(kStopKey, Bytes(std::to_string(rendezvous.rank)));
        stop_posted = true;
      }
      if (!stop_seen && client->check({kStopKey})) {
        stop_seen = true;
        on_event(WatchdogEvent::kStopRequested, "");
      }
      const double now = util::MonotonicSeconds();
      std::vector<std::string> silent;
      for (int r = 0; r < world; ++r) {
        if (r == rendezvous.rank) continue;
        const int64_t count = client->add(absl::StrCat(kHeartbeatPrefix, r), 0);
        if (count != last_count[r]) {
          last_count[r] = count;
          last_change[r] = now;
        } else if (now - last_change[r] > peer_timeout) {
          silent.push_back(absl::StrCat(r));
        }
      }
      if (!silent.empty()) {
        lost(absl::StrCat(silent.size() == 1 ? "rank " : "ranks ",
                          absl::StrJoin(silent, ", "),
                          " sent no heartbeat for ", peer_timeout,
                          " s (dead or hung)"));
        return;
      }
    } catch (const std::exception& e) {
      lost(absl::StrCat("rank 0 (it serves the rendezvous store at ",
                        store_address, ") is unreachable: ", ErrorText(e)));
      return;
    }
  }
}

}  // namespace luxrl::learner
