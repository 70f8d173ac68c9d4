// Data-parallel training across processes and machines on LibTorch's c10d (docs/platform.md): torchrun's
// environment (RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR, MASTER_PORT) or the `distributed:`
// config section, rendezvous through a c10d::TCPStore served by rank 0, and a process group:
// Gloo on CPU, NCCL on CUDA in a build against a CUDA LibTorch (LLANIM_CUDA, README "Scaling
// out"). Every rank holds the whole model; the global batch of streams is split between the
// ranks, gradients are summed in buckets and averaged, so every rank takes the same optimiser
// step as one process would on the whole batch.
//
// A failed or vanished peer surfaces as a DistributedError naming the operation, this rank and
// the cause (Gloo reports a closed connection at once; a stuck peer fails after `timeout_s`).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/util/error.h"

namespace llanim::config {
class Config;
}

namespace llanim::train {

struct DistributedError : Error {
  using Error::Error;
};

struct DistributedConfig {
  int64_t world_size = 1;      // distributed.world_size / WORLD_SIZE
  int64_t rank = 0;            // distributed.rank / RANK
  int64_t local_rank = 0;      // distributed.local_rank / LOCAL_RANK (the GPU with device cuda)
  std::string master_addr = "127.0.0.1";  // distributed.master_addr / MASTER_ADDR
  int64_t master_port = 29500; // distributed.master_port / MASTER_PORT
  std::string backend = "auto";  // distributed.backend: auto | gloo | nccl
  std::string interface;       // distributed.interface / GLOO_SOCKET_IFNAME; empty: see gloo_device
  double timeout_s = 300.0;    // distributed.timeout_s: rendezvous and every collective
  double bucket_mb = 25.0;     // distributed.bucket_mb: gradient bucket size

  bool enabled() const { return world_size > 1; }
  // The `distributed:` section, with torchrun's environment variables taking precedence where set.
  // Error naming the variable or key on a malformed value (rank outside [0, world_size), ...).
  static DistributedConfig from_config(const config::Config& cfg);
};

// A loopback TCP port nobody listens on right now (the kernel's pick), for local launches and
// tests; Error when no socket can be bound.
int free_loopback_port();

// One process's membership of the process group. world_size 1 needs no group: every collective
// is then the identity, so the trainer runs one code path.
class ProcessGroup {
 public:
  // Rendezvous: rank 0 serves the TCPStore at master_addr:master_port, every rank connects and the
  // group is built. Error after timeout_s when not every rank arrives.
  // device: where the tensors handed to the collectives live (CPU for Gloo, CUDA for NCCL).
  explicit ProcessGroup(const DistributedConfig& config, torch::Device device = torch::kCPU);
  ~ProcessGroup();
  ProcessGroup(const ProcessGroup&) = delete;
  ProcessGroup& operator=(const ProcessGroup&) = delete;

  int64_t rank() const { return config_.rank; }
  int64_t world_size() const { return config_.world_size; }
  bool is_main() const { return config_.rank == 0; }
  const DistributedConfig& config() const { return config_; }
  const std::string& backend() const { return backend_; }

  // Each tensor in place: rank `root`'s values on every rank.
  void broadcast(std::vector<torch::Tensor> tensors, int64_t root, const std::string& what);
  // In place: the sum over ranks.
  void all_reduce_sum(std::vector<torch::Tensor> tensors, const std::string& what);
  // Sum over ranks of a few numbers (losses, counts), in float64.
  std::vector<double> all_reduce_sum(const std::vector<double>& values, const std::string& what);
  // x: (n, ...) on every rank, same shape -> (world_size * n, ...): the ranks' tensors in rank order.
  torch::Tensor all_gather_cat(const torch::Tensor& x, const std::string& what);
  // Waits for every rank.
  void barrier(const std::string& what);

 private:
  struct Impl;
  DistributedConfig config_;
  std::string backend_;
  std::unique_ptr<Impl> impl_;
};

// Averages gradients over the ranks, as PyTorch's DistributedDataParallel does after backward:
// parameters are grouped into buckets of about bucket_mb (in reverse registration order, the order
// backward produces them), each bucket is flattened into one buffer, all buckets are all-reduced
// asynchronously and then waited for, divided by the world size and copied back into .grad. A
// parameter without a gradient on this step counts as zeros (every rank must send every bucket).
class GradientAverager {
 public:
  GradientAverager(std::vector<torch::Tensor> params, ProcessGroup& group);
  void average();
  int64_t buckets() const { return static_cast<int64_t>(buckets_.size()); }

 private:
  struct Bucket {
    std::vector<size_t> params;   // indices into params_
    torch::Tensor flat;           // (numel,) of the bucket's dtype and device
  };
  std::vector<torch::Tensor> params_;
  std::vector<Bucket> buckets_;
  ProcessGroup& group_;
};

}  // namespace llanim::train
