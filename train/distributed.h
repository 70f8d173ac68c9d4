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
#include <functional>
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
  enum class Backend { Auto, Gloo, Nccl };
  Backend backend = Backend::Auto;  // distributed.backend: auto | gloo | nccl (auto: nccl on CUDA, else gloo)
  std::string interface;       // distributed.interface / GLOO_SOCKET_IFNAME; empty: see gloo_device
  double timeout_s = 300.0;    // distributed.timeout_s: rendezvous and every collective
  double bucket_mb = 25.0;     // distributed.bucket_mb: gradient bucket size
  bool overlap = true;         // distributed.overlap: all-reduce buckets during backward (GradientAverager)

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
  const char* backend() const { return backend_ == DistributedConfig::Backend::Nccl ? "nccl" : "gloo"; }

  // Each tensor in place: rank `root`'s values on every rank.
  void broadcast(std::vector<torch::Tensor> tensors, int64_t root, const std::string& what);
  // In place: the sum over ranks.
  void all_reduce_sum(std::vector<torch::Tensor> tensors, const std::string& what);
  // Starts an in-place sum over ranks of `tensor` and returns at once; the returned function
  // waits for it (DistributedError on failure). A no-op with one process.
  std::function<void()> start_all_reduce_sum(torch::Tensor tensor, const std::string& what);
  // Sum over ranks of a few numbers (losses, counts), in float64.
  std::vector<double> all_reduce_sum(const std::vector<double>& values, const std::string& what);
  // x: (n, ...) on every rank, same shape -> (world_size * n, ...): the ranks' tensors in rank order.
  torch::Tensor all_gather_cat(const torch::Tensor& x, const std::string& what);
  // Waits for every rank.
  void barrier(const std::string& what);

 private:
  struct Impl;
  DistributedConfig config_;
  DistributedConfig::Backend backend_ = DistributedConfig::Backend::Gloo;   // Gloo or Nccl, never Auto
  std::unique_ptr<Impl> impl_;
};

// Averages gradients over the ranks as PyTorch's DistributedDataParallel does: parameters are
// grouped into buckets of about bucket_mb (in reverse registration order, the order backward
// produces them), each bucket is one flat buffer. With `overlap` (distributed.overlap) a hook on
// every parameter copies its gradient into its bucket as soon as backward has computed it, and a
// bucket whose gradients are all in starts its all-reduce while backward goes on; average(), after
// backward, starts what is left, waits for every bucket, divides by the world size and copies the
// means back into .grad. Without overlap every bucket is filled and all-reduced after backward.
// A parameter without a gradient on this step counts as zeros (every rank sends every bucket).
class GradientAverager {
 public:
  GradientAverager(std::vector<torch::Tensor> params, ProcessGroup& group, bool overlap = true);
  ~GradientAverager();   // the parameters' hooks outlive it and then do nothing
  // Before backward: the hooks of this step may start buckets.
  void arm();
  void average();
  int64_t buckets() const { return static_cast<int64_t>(buckets_.size()); }

 private:
  struct Bucket {
    std::vector<size_t> params;   // indices into params_
    std::vector<int64_t> offset;  // each one's place in `flat`
    torch::Tensor flat;           // (numel,) of the bucket's dtype and device
    int64_t ready = 0;            // parameters whose gradient this step is in `flat`
    std::function<void()> wait;   // the started all-reduce, when it is
  };
  void on_gradient(size_t param, const torch::Tensor& grad);
  void start(Bucket& b);

  std::vector<torch::Tensor> params_;
  std::vector<Bucket> buckets_;
  std::vector<std::pair<size_t, int64_t>> where_;   // per parameter: (bucket, index in bucket)
  std::vector<char> has_grad_;                       // per parameter, this step
  ProcessGroup& group_;
  bool overlap_ = true, armed_ = false;
  std::shared_ptr<GradientAverager*> self_;   // the hooks hold a weak reference to it
};

}  // namespace llanim::train
