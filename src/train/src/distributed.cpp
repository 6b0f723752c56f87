#include "distributed.h"

// LibTorch's headers expose ProcessGroupGloo only with USE_C10D_GLOO (Debian's libtorch-dev is
// built with it; the Gloo headers come from libgloo-dev).
#ifndef USE_C10D_GLOO
#define USE_C10D_GLOO 1
#endif
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include <chrono>
#include <csignal>
#include <sstream>

#include "cogdrive/core/error.h"
#include "cogdrive/core/hash.h"

namespace cogdrive::train {

struct ProcessGroup::Impl {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;
};

namespace {

std::string Where(const DistributedOptions& o) {
  std::ostringstream out;
  out << "distributed training, rank " << o.rank << " of " << o.world_size << " (master " << o.master_addr << ":"
      << o.master_port << ")";
  return out.str();
}

// c10d reports failures as c10::Error (std::exception); ours name the rank and operation.
template <typename F>
void Guarded(const DistributedOptions& o, const std::string& what, F&& f) {
  try {
    f();
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    std::string message = e.what();
    const size_t cut = message.find("\nException raised from");  // c10's C++ backtrace
    if (cut != std::string::npos) message.resize(cut);
    throw Error(Where(o) + ": " + what + " failed within the " + std::to_string(static_cast<int>(o.timeout_s)) +
                " s timeout (another rank stopped, never joined, or cannot be reached): " + message);
  }
}

}  // namespace

ProcessGroup::ProcessGroup(const DistributedOptions& options) : options_(options), impl_(std::make_unique<Impl>()) {
  // A write to a peer that has died (Gloo's and the store's sockets) must fail with EPIPE,
  // which Guarded reports with this rank and the collective, not end this process silently
  // by SIGPIPE's default action (as Python, which PyTorch usually runs under, ignores it).
  std::signal(SIGPIPE, SIG_IGN);
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(options.timeout_s * 1000));
  Guarded(options_, "the rendezvous", [&] {
    c10d::TCPStoreOptions so;
    so.port = static_cast<uint16_t>(options.master_port);
    so.isServer = options.rank == 0;
    so.numWorkers = options.world_size;
    so.waitWorkers = true;
    so.timeout = timeout;
    impl_->store = c10::make_intrusive<c10d::TCPStore>(options.master_addr, so);
    auto go = c10d::ProcessGroupGloo::Options::create();
    go->timeout = timeout;
    // Gloo's transport binds to the address this host uses to reach the master (loopback for
    // a local run), so ranks on other machines find it.
    go->devices.push_back(options.master_addr == "127.0.0.1" || options.master_addr == "localhost"
                              ? c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1")
                              : c10d::ProcessGroupGloo::createDefaultDevice());
    impl_->group = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, options.rank, options.world_size, go);
  });
}

ProcessGroup::~ProcessGroup() = default;

void ProcessGroup::AllReduceSum(torch::Tensor& tensor, const std::string& what) {
  Guarded(options_, what, [&] {
    std::vector<at::Tensor> t = {tensor};
    impl_->group->allreduce(t)->wait();
  });
}

void ProcessGroup::Broadcast(torch::Tensor& tensor, const std::string& what) {
  Guarded(options_, what, [&] {
    std::vector<at::Tensor> t = {tensor};
    impl_->group->broadcast(t)->wait();
  });
}

void ProcessGroup::Barrier(const std::string& what) {
  Guarded(options_, what, [&] { impl_->group->barrier()->wait(); });
}

void ProcessGroup::CheckSame(const std::string& text, const std::string& what) {
  const std::string mine = std::to_string(Fnv1a(text));  // the same on every machine and build
  std::vector<std::string> all(options_.world_size);
  Guarded(options_, "comparing the " + what, [&] {
    impl_->store->set(what + "/" + std::to_string(options_.rank), std::vector<uint8_t>(mine.begin(), mine.end()));
    for (int r = 0; r < options_.world_size; ++r) {
      const std::vector<uint8_t> v = impl_->store->get(what + "/" + std::to_string(r));
      all[r].assign(v.begin(), v.end());
    }
  });
  std::string differ;
  for (int r = 0; r < options_.world_size; ++r)
    if (all[r] != all[0]) differ += (differ.empty() ? "" : ", ") + std::to_string(r);
  if (!differ.empty())
    throw ConfigError("train", Where(options_) + ": the " + what + " of rank(s) " + differ +
                                   " differs from rank 0's; every rank must run the same config");
}

}  // namespace cogdrive::train
