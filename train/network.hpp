#pragma once
// The landmarks-to-weights networks (paper, section 3.4). Internal to train/
// and its tests: this header includes torch (~30 s a translation unit).
//
//   none: 136 inputs -> MLP -> K sigmoids
//   conv: per-region 1D-conv stacks -> region vectors, concatenated -> MLP -> K
//   full: per-region convs -> group MLPs for targets read from several regions
//         -> one small MLP head per target -> sigmoid
//
// Every per-region, per-group and per-target piece is one slice of a stacked
// tensor, so a forward pass is a handful of batched ops (grouped conv1d,
// bmm, one matmul per source for the heads), not a loop over 53 modules. Regions of different lengths are zero-padded to
// the longest and masked after each conv, which makes the padded form equal
// to running each region's own conv on its own points (tests/test_train.cpp).
#include <torch/torch.h>

#include <array>
#include <cstdint>
#include <string>

#include "train/regions.hpp"
#include "train/variant.hpp"

namespace fxr::train {

class LandmarkNetImpl : public torch::nn::Module {
 public:
  LandmarkNetImpl(Variant variant, const RegionMap& regions, const NetworkSizes& sizes, int align_size);

  // landmarks [N,68,2] in the align_size frame -> weights [N,K] in (0,1).
  torch::Tensor forward(const torch::Tensor& landmarks);
  // [N,R,H]: each region's hidden vector (conv and full).
  torch::Tensor region_features(const torch::Tensor& normalised) const;
  // Landmarks mapped to about [-1,1] (what every variant sees first).
  torch::Tensor normalise(const torch::Tensor& landmarks) const;

  // Xavier-uniform weights (fan sizes of the unpadded pieces), zero biases,
  // drawn from fxr::Rng(seed): no dependence on torch's global generator.
  void initialise(uint64_t seed);
  // Learnable values, padding excluded.
  int64_t parameter_count() const;

 private:
  torch::Tensor add(const std::string& name, std::vector<int64_t> shape);
  // Internally regions, groups and targets lead ([R,N,...]): batched matmuls.
  torch::Tensor regions_rnh(const torch::Tensor& normalised) const;
  torch::Tensor groups_gnh(const torch::Tensor& rv) const;

  Variant variant_;
  RegionMap regions_;
  NetworkSizes sizes_;
  float half_size_;
  int64_t k_, r_ = 0, g_ = 0, l_ = 0, gr_ = 0;  // targets, regions, groups, max points, max regions a group
  torch::Tensor tap_index_, conv_mask_;  // gather conv1's windows, zero the padding
  torch::Tensor group_index_, group_mask_, unsort_;
  // none: mlp; conv: convs + mlp; full: convs + group + heads.
  torch::Tensor conv1_w_, conv1_b_, conv2_w_, conv2_b_, region_w_, region_b_;
  torch::Tensor group_w_, group_b_;
  struct Heads {  // the targets of one source; their heads side by side
    int source = 0;
    std::vector<int64_t> targets;  // original indices
    torch::Tensor w1, b1, w2, b2;  // [H, K_s*hh], [K_s*hh], [K_s, hh], [K_s]
  };
  std::vector<Heads> heads_;
  std::vector<torch::Tensor> mlp_w_, mlp_b_;
};
TORCH_MODULE(LandmarkNet);

// Adam with L2 weight decay: torch::optim::Adam's update (1.13, no amsgrad),
// op for op in float, but one pass over each parameter's memory that also
// zeroes its gradient for the next backward. At batch 16 the ~10 separate
// tensor ops per parameter of torch's Adam cost as much as the forward pass.
class FusedAdam {
 public:
  struct Options {
    double lr = 1e-3, beta1 = 0.9, beta2 = 0.999, eps = 1e-8, weight_decay = 0;
  };
  FusedAdam(std::vector<torch::Tensor> params, const Options& o);
  void set_lr(double lr) { o_.lr = lr; }
  // Needs every gradient (after backward); leaves them zero.
  void step();
  void save(torch::serialize::OutputArchive& a) const;
  void load(torch::serialize::InputArchive& a);

 private:
  std::vector<torch::Tensor> params_, m_, v_;
  Options o_;
  int64_t step_ = 0;
};

// The training loss (paper): w_all * MSE(all weights) + w_active * MSE(the
// weights whose truth is > 0; 0 when none is). Returns {loss, all, active}.
std::array<torch::Tensor, 3> loss_terms(const torch::Tensor& pred, const torch::Tensor& truth, double w_all,
                                        double w_active);


}  // namespace fxr::train
