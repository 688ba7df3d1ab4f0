#include "learner/collectives.h"

#include <chrono>
#include <string>
#include <utility>

#define USE_C10D_GLOO 1
#include "absl/strings/str_cat.h"
#include "torch/csrc/distributed/c10d/ProcessGroupGloo.hpp"
#include "torch/csrc/distributed/c10d/TCPStore.hpp"

namespace luxrl::learner {
namespace {

absl::Status C10dError(const std::string& what, const std::exception& e) {
  // c10d reports timeouts and lost peers alike as c10::Error text.
  return absl::UnavailableError(absl::StrCat("c10d ", what, ": ", e.what()));
}

}  // namespace

struct Collectives::Impl {
  config::Rendezvous rendezvous;
  c10::intrusive_ptr<c10d::TCPStore> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;
};

Collectives::Collectives(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Collectives::~Collectives() = default;

absl::StatusOr<std::unique_ptr<Collectives>> Collectives::Connect(
    const config::Rendezvous& rendezvous, int timeout_ms,
    const std::function<void(int port)>& on_store_bound) {
  if (timeout_ms <= 0) {
    return absl::InvalidArgumentError("collectives: timeout must be > 0 ms");
  }
  auto impl = std::make_unique<Impl>();
  impl->rendezvous = rendezvous;
  const auto timeout = std::chrono::milliseconds(timeout_ms);
  try {
    c10d::TCPStoreOptions options;
    options.port = static_cast<uint16_t>(rendezvous.master_port);
    options.isServer = rendezvous.rank == 0;
    options.numWorkers = rendezvous.world_size;
    options.waitWorkers = false;
    options.timeout = timeout;
    impl->store = c10::make_intrusive<c10d::TCPStore>(rendezvous.master_addr,
                                                      options);
    if (rendezvous.rank == 0 && on_store_bound) {
      on_store_bound(impl->store->getPort());
    }
    auto group_options = c10d::ProcessGroupGloo::Options::create();
    group_options->timeout = timeout;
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
  // One flat buffer, one collective: Gloo takes one tensor per rank per call
  // and a call's latency dominates small tensors.
  std::vector<torch::Tensor> flat_parts;
  flat_parts.reserve(tensors.size());
  for (const torch::Tensor& t : tensors) flat_parts.push_back(t.reshape({-1}));
  std::vector<torch::Tensor> buffer = {torch::cat(flat_parts)};
  try {
    impl_->group->allreduce(buffer)->wait();
  } catch (const std::exception& e) {
    return C10dError("allreduce", e);
  }
  buffer[0].div_(world_size());
  int64_t offset = 0;
  for (torch::Tensor& t : tensors) {
    const int64_t n = t.numel();
    t.copy_(buffer[0].slice(0, offset, offset + n).view_as(t));
    offset += n;
  }
  return absl::OkStatus();
}

absl::Status Collectives::Broadcast(std::vector<torch::Tensor>& tensors) {
  if (world_size() == 1 || tensors.empty()) return absl::OkStatus();
  try {
    // One tensor per call: Gloo's broadcast takes a single input per rank.
    for (torch::Tensor& t : tensors) {
      std::vector<torch::Tensor> one = {t};
      impl_->group->broadcast(one)->wait();
    }
  } catch (const std::exception& e) {
    return C10dError("broadcast", e);
  }
  return absl::OkStatus();
}

}  // namespace luxrl::learner
