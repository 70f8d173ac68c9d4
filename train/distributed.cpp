// The c10d process group of data-parallel training (see distributed.h).
//
// Debian's LibTorch is built with Gloo, but its c10d headers only declare ProcessGroupGloo when
// USE_C10D_GLOO is defined (PyTorch's build defines it); the Gloo headers come from libgloo-dev.
#define USE_C10D_GLOO 1
#ifdef LLANIM_CUDA
#define USE_C10D_NCCL 1
#endif

#include "train/distributed.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <sstream>

#include <spdlog/spdlog.h>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#ifdef LLANIM_CUDA
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif

#include "core/config/config.h"

namespace llanim::train {

namespace {

// The first line of an exception's message, without LibTorch's C++ backtrace.
std::string short_message(const std::exception& e) {
  std::string m;
  if (const auto* c = dynamic_cast<const c10::Error*>(&e)) m = c->what_without_backtrace();
  else m = e.what();
  const auto nl = m.find('\n');
  if (nl != std::string::npos) m = m.substr(0, nl);
  return m;
}

const char* env(const char* name) {
  const char* v = std::getenv(name);
  return v && *v ? v : nullptr;
}

int64_t env_int(const char* name, int64_t fallback) {
  const char* v = env(name);
  if (!v) return fallback;
  char* end = nullptr;
  const long long x = std::strtoll(v, &end, 10);
  if (end == v || *end != '\0')
    throw DistributedError(std::string("environment variable ") + name + "='" + v + "' is not an integer");
  return x;
}

bool is_loopback(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

}  // namespace

int free_loopback_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  const bool ok = fd >= 0 && ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 &&
                  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0;
  if (fd >= 0) ::close(fd);
  if (!ok) throw DistributedError("distributed: cannot bind a loopback socket to find a free port");
  return ntohs(a.sin_port);
}

DistributedConfig DistributedConfig::from_config(const config::Config& cfg) {
  DistributedConfig c;
  c.world_size = env_int("WORLD_SIZE", cfg.get_int("distributed.world_size"));
  c.rank = env_int("RANK", cfg.get_int("distributed.rank"));
  c.local_rank = env_int("LOCAL_RANK", cfg.get_int("distributed.local_rank"));
  c.master_addr = env("MASTER_ADDR") ? env("MASTER_ADDR") : cfg.get_string("distributed.master_addr");
  c.master_port = env_int("MASTER_PORT", cfg.get_int("distributed.master_port"));
  const std::string backend = cfg.get_string("distributed.backend");
  if (backend == "auto") c.backend = DistributedConfig::Backend::Auto;
  else if (backend == "gloo") c.backend = DistributedConfig::Backend::Gloo;
  else if (backend == "nccl") c.backend = DistributedConfig::Backend::Nccl;
  else throw DistributedError(config_message("distributed.backend", "must be auto, gloo or nccl, not '" + backend + "'"));
  if (env("GLOO_SOCKET_IFNAME")) c.interface = env("GLOO_SOCKET_IFNAME");
  else if (!cfg.is_null("distributed.interface")) c.interface = cfg.get_string("distributed.interface");
  c.timeout_s = cfg.get_double("distributed.timeout_s");
  c.bucket_mb = cfg.get_double("distributed.bucket_mb");
  c.overlap = cfg.get_bool("distributed.overlap");
  if (c.world_size < 1) throw DistributedError("distributed: world size must be at least 1, not " + std::to_string(c.world_size) + " (WORLD_SIZE or distributed.world_size)");
  if (c.rank < 0 || c.rank >= c.world_size)
    throw DistributedError("distributed: rank " + std::to_string(c.rank) + " is outside [0, " + std::to_string(c.world_size) +
                           ") (RANK or distributed.rank)");
  if (c.local_rank < 0) throw DistributedError("distributed: local rank must not be negative (LOCAL_RANK or distributed.local_rank)");
  if (c.master_port < 1 || c.master_port > 65535)
    throw DistributedError("distributed: master port " + std::to_string(c.master_port) + " is not a TCP port (MASTER_PORT or distributed.master_port)");
  if (!(c.timeout_s > 0)) throw DistributedError(config_message("distributed.timeout_s", "must be positive"));
  if (!(c.bucket_mb > 0)) throw DistributedError(config_message("distributed.bucket_mb", "must be positive"));
  return c;
}

struct ProcessGroup::Impl {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroup> pg;
  torch::Device device = torch::kCPU;
};

ProcessGroup::ProcessGroup(const DistributedConfig& config, torch::Device device)
    : config_(config), impl_(std::make_unique<Impl>()) {
  impl_->device = device;
  using Backend = DistributedConfig::Backend;
  backend_ = config.backend == Backend::Auto ? (device.is_cuda() ? Backend::Nccl : Backend::Gloo) : config.backend;
  if (backend_ == Backend::Nccl && !device.is_cuda())
    throw DistributedError(config_message("distributed.backend", "nccl needs runtime.device cuda"));
  if (backend_ == Backend::Gloo && device.is_cuda())
    throw DistributedError(config_message("distributed.backend", "gloo runs on CPU tensors; use nccl (or auto) with runtime.device cuda"));
  if (!config.enabled()) return;
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(config.timeout_s * 1000.0));
  const std::string where = config.master_addr + ":" + std::to_string(config.master_port);
  const std::string who = "rank " + std::to_string(config.rank) + " of " + std::to_string(config.world_size);
  try {
    c10d::TCPStoreOptions so;
    so.port = static_cast<uint16_t>(config.master_port);
    so.isServer = config.rank == 0;
    so.numWorkers = static_cast<size_t>(config.world_size);
    so.waitWorkers = true;
    so.timeout = timeout;
    impl_->store = c10::make_intrusive<c10d::TCPStore>(config.master_addr, so);
  } catch (const std::exception& e) {
    throw DistributedError("distributed: rendezvous at " + where + " failed on " + who + " within " +
                           std::to_string(static_cast<int64_t>(config.timeout_s)) + " s (" + short_message(e) +
                           "); are all " + std::to_string(config.world_size) +
                           " processes started with the same MASTER_ADDR, MASTER_PORT and WORLD_SIZE, and is the port free?");
  }
  try {
    if (backend_ == Backend::Gloo) {
      auto opts = c10d::ProcessGroupGloo::Options::create(timeout);
      if (!config.interface.empty())
        opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(config.interface));
      else if (is_loopback(config.master_addr))
        opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
      else
        opts->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
      impl_->pg = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, static_cast<int>(config.rank),
                                                              static_cast<int>(config.world_size), opts);
    } else {
#ifdef LLANIM_CUDA
      auto opts = c10d::ProcessGroupNCCL::Options::create();
      opts->timeout = timeout;
      impl_->pg = c10::make_intrusive<c10d::ProcessGroupNCCL>(impl_->store, static_cast<int>(config.rank),
                                                              static_cast<int>(config.world_size), opts);
#else
      throw DistributedError("distributed.backend nccl needs llanim built against a CUDA LibTorch (cmake -DLLANIM_CUDA=ON, README \"Scaling out\")");
#endif
    }
  } catch (const DistributedError&) {
    throw;
  } catch (const std::exception& e) {
    throw DistributedError("distributed: rendezvous at " + where + " failed on " + who + " within " +
                           std::to_string(static_cast<int64_t>(config.timeout_s)) + " s while connecting the " +
                           backend() + " process group (" + short_message(e) + "); did every rank start?");
  }
  spdlog::debug("distributed: {} joined {} at {}", who, backend(), where);
}

ProcessGroup::~ProcessGroup() = default;

namespace {

std::string failure(const DistributedConfig& c, const std::string& what, const std::exception& e) {
  return "distributed: " + what + " failed on rank " + std::to_string(c.rank) + " of " + std::to_string(c.world_size) +
         ": another process has stopped or is not responding (" + short_message(e) + ")";
}

// Starts collectives with `launch` (which returns their Work handles) and waits for all of them;
// any failure, at the start or while waiting, becomes a DistributedError.
template <class Launch>
void run_collectives(const DistributedConfig& c, const std::string& what, const Launch& launch) {
  std::vector<c10::intrusive_ptr<c10d::Work>> works;
  try {
    works = launch();
    for (auto& w : works) w->wait();
  } catch (const std::exception& e) {
    throw DistributedError(failure(c, what, e));
  }
}

}  // namespace

void ProcessGroup::broadcast(std::vector<torch::Tensor> tensors, int64_t root, const std::string& what) {
  if (!impl_->pg) return;
  c10d::BroadcastOptions o;
  o.rootRank = root;
  run_collectives(config_, what, [&] {
    std::vector<c10::intrusive_ptr<c10d::Work>> works;
    for (auto& t : tensors) {
      std::vector<at::Tensor> one{t};
      works.push_back(impl_->pg->broadcast(one, o));
    }
    return works;
  });
}

void ProcessGroup::all_reduce_sum(std::vector<torch::Tensor> tensors, const std::string& what) {
  if (!impl_->pg) return;
  run_collectives(config_, what, [&] {
    std::vector<c10::intrusive_ptr<c10d::Work>> works;
    for (auto& t : tensors) {
      std::vector<at::Tensor> one{t};
      works.push_back(impl_->pg->allreduce(one));
    }
    return works;
  });
}

std::function<void()> ProcessGroup::start_all_reduce_sum(torch::Tensor tensor, const std::string& what) {
  if (!impl_->pg) return [] {};
  c10::intrusive_ptr<c10d::Work> work;
  try {
    std::vector<at::Tensor> one{tensor};
    work = impl_->pg->allreduce(one);
  } catch (const std::exception& e) {
    throw DistributedError(failure(config_, what, e));
  }
  const DistributedConfig config = config_;
  return [work, config, what] {
    try {
      work->wait();
    } catch (const std::exception& e) {
      throw DistributedError(failure(config, what, e));
    }
  };
}

std::vector<double> ProcessGroup::all_reduce_sum(const std::vector<double>& values, const std::string& what) {
  if (!impl_->pg) return values;
  auto t = torch::tensor(values, torch::kFloat64).to(impl_->device);
  all_reduce_sum(std::vector<torch::Tensor>{t}, what);
  t = t.cpu();
  return std::vector<double>(t.data_ptr<double>(), t.data_ptr<double>() + t.numel());
}

torch::Tensor ProcessGroup::all_gather_cat(const torch::Tensor& x, const std::string& what) {
  if (!impl_->pg) return x;
  std::vector<std::vector<at::Tensor>> out(1);
  for (int64_t r = 0; r < world_size(); ++r) out[0].push_back(torch::empty_like(x));
  std::vector<at::Tensor> in{x.contiguous()};
  run_collectives(config_, what, [&] { return std::vector<c10::intrusive_ptr<c10d::Work>>{impl_->pg->allgather(out, in)}; });
  return torch::cat(out[0], 0);
}

void ProcessGroup::barrier(const std::string& what) {
  if (!impl_->pg) return;
  run_collectives(config_, what, [&] { return std::vector<c10::intrusive_ptr<c10d::Work>>{impl_->pg->barrier()}; });
}

GradientAverager::GradientAverager(std::vector<torch::Tensor> params, ProcessGroup& group, bool overlap)
    : params_(std::move(params)), group_(group), overlap_(overlap) {
  const int64_t cap = static_cast<int64_t>(group.config().bucket_mb * 1024.0 * 1024.0);
  where_.resize(params_.size());
  has_grad_.assign(params_.size(), 0);
  Bucket current;
  int64_t bytes = 0, numel = 0;
  auto close = [&] {
    if (current.params.empty()) return;
    const auto& p0 = params_[current.params.front()];
    current.flat = torch::zeros({numel}, p0.options().requires_grad(false));
    for (size_t i = 0; i < current.params.size(); ++i) where_[current.params[i]] = {buckets_.size(), static_cast<int64_t>(i)};
    buckets_.push_back(std::move(current));
    current = Bucket{};
    bytes = numel = 0;
  };
  for (size_t k = params_.size(); k-- > 0;) {
    const auto& p = params_[k];
    if (!current.params.empty()) {
      const auto& p0 = params_[current.params.front()];
      if (p.scalar_type() != p0.scalar_type() || p.device() != p0.device()) close();
    }
    current.params.push_back(k);
    current.offset.push_back(numel);
    bytes += p.numel() * static_cast<int64_t>(p.element_size());
    numel += p.numel();
    if (bytes >= cap) close();
  }
  close();
  self_ = std::make_shared<GradientAverager*>(this);
  if (group_.world_size() > 1 && overlap_) {
    const std::weak_ptr<GradientAverager*> weak = self_;
    for (size_t k = 0; k < params_.size(); ++k)
      if (params_[k].requires_grad())
        params_[k].register_hook([weak, k](const torch::Tensor& g) {
          if (const auto self = weak.lock()) (*self)->on_gradient(k, g);
        });
  }
}

GradientAverager::~GradientAverager() = default;

void GradientAverager::arm() {
  if (group_.world_size() == 1) return;
  for (auto& b : buckets_) {
    b.ready = 0;
    b.wait = nullptr;
  }
  std::fill(has_grad_.begin(), has_grad_.end(), 0);
  armed_ = overlap_;
}

void GradientAverager::on_gradient(size_t param, const torch::Tensor& grad) {
  if (!armed_) return;   // a backward outside a training step (none today), or overlap off
  torch::NoGradGuard no_grad;
  const auto [bi, i] = where_[param];
  Bucket& b = buckets_[bi];
  const auto& p = params_[param];
  b.flat.slice(0, b.offset[static_cast<size_t>(i)], b.offset[static_cast<size_t>(i)] + p.numel()).copy_(grad.reshape({-1}));
  if (!has_grad_[param]) {
    has_grad_[param] = 1;
    if (++b.ready == static_cast<int64_t>(b.params.size())) start(b);
  }
}

void GradientAverager::start(Bucket& b) {
  b.wait = group_.start_all_reduce_sum(b.flat, "all-reduce of the gradients");
}

void GradientAverager::average() {
  if (group_.world_size() == 1) return;
  torch::NoGradGuard no_grad;
  armed_ = false;
  // What the hooks have not started: filled from .grad now (or zeros), then started.
  for (auto& b : buckets_) {
    if (b.wait) continue;
    for (size_t i = 0; i < b.params.size(); ++i) {
      const size_t k = b.params[i];
      if (has_grad_[k]) continue;
      const auto& p = params_[k];
      auto dst = b.flat.slice(0, b.offset[i], b.offset[i] + p.numel());
      if (p.grad().defined()) dst.copy_(p.grad().reshape({-1}));
      else dst.zero_();
    }
    start(b);
  }
  for (auto& b : buckets_) b.wait();
  const double inv = 1.0 / static_cast<double>(group_.world_size());
  for (auto& b : buckets_) {
    b.flat.mul_(inv);
    for (size_t i = 0; i < b.params.size(); ++i) {
      auto& p = params_[b.params[i]];
      const auto src = b.flat.slice(0, b.offset[i], b.offset[i] + p.numel()).view(p.sizes());
      if (p.grad().defined()) p.mutable_grad().copy_(src);
      else p.mutable_grad() = src.clone();
    }
    b.wait = nullptr;
  }
}

}  // namespace llanim::train
