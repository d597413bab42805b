#pragma once
// The landmarks-to-weights networks (paper, section 3.4). Internal to train/
// and its tests: this header includes torch (~30 s a translation unit).
//
// Every variant first standardises its input, (x - mean) * scale per
// coordinate (mean and 1/std of the training split, buffers of the network so
// checkpoints and ONNX files carry them), and ends in a sigmoid or a clamped
// linear output (variant.hpp).
//
//   none: 136 inputs -> MLP -> K outputs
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
  // The input statistics start as the frame's centre and half size (landmarks
  // to about [-1,1]); set_input_statistics replaces them. Parameters start at 0:
  // call initialise. Throws fxr::Error when sizes.kernel is even.
  LandmarkNetImpl(Variant variant, const RegionMap& regions, const NetworkSizes& sizes, Output output, int align_size);

  // landmarks [N,68,2] in the align_size frame -> weights [N,K]: in (0,1)
  // (sigmoid), or in [0,1] when not training (linear; raw while training).
  // With sizes.symmetric the logits are the mean of the face's and its mirror
  // image's. Throws fxr::Error unless landmarks is [N,68,2].
  torch::Tensor forward(const torch::Tensor& landmarks);
  // [N,K] before the output function.
  torch::Tensor logits(const torch::Tensor& landmarks);
  // [N,R,H]: each region's hidden vector. Requires: variant conv or full, and
  // `normalised` from normalise().
  torch::Tensor region_features(const torch::Tensor& normalised) const;
  // (landmarks - mean) * scale: what every variant sees first.
  torch::Tensor normalise(const torch::Tensor& landmarks) const;

  // mean and std: 136 floats each (point-major, x then y); std > 0. Throws
  // fxr::Error for another count, a std not > 0 or a non-finite mean.
  void set_input_statistics(const std::vector<float>& mean, const std::vector<float>& std);
  // Xavier-uniform weights (fan sizes of the unpadded pieces), zero biases,
  // drawn from fxr::Rng(seed): no dependence on torch's global generator.
  // Zeroes every parameter first, so set_output_bias must come after it.
  void initialise(uint64_t seed);
  // The last layer's biases at each target's training mean (`mean`, K
  // values in [0,1]; its logit for the sigmoid output, clamped to
  // [1e-3, 1-1e-3]): the network starts at the mean-weights predictor, and a
  // rarely active target need not fight its way up from 0.5. The linear output
  // takes the clamped mean itself. Throws fxr::Error unless mean.size() == K.
  void set_output_bias(const std::vector<float>& mean);
  // Learnable values, padding excluded.
  int64_t parameter_count() const;

 private:
  torch::Tensor add(const std::string& name, std::vector<int64_t> shape);
  // Internally regions, groups and targets lead ([R,N,...]): batched matmuls.
  torch::Tensor regions_rnh(const torch::Tensor& normalised) const;
  torch::Tensor groups_gnh(const torch::Tensor& rv) const;
  torch::Tensor context(const torch::Tensor& normalised) const;  // [N,C]
  torch::Tensor body(const torch::Tensor& landmarks);             // logits of one view

  torch::Tensor& last_bias(int64_t target, int64_t& index);

  Variant variant_;
  Output output_;
  RegionMap regions_;
  NetworkSizes sizes_;
  torch::Tensor input_mean_, input_scale_;  // [1,68,2]
  // The mirror image: points mirror_points, x' = mirror_offset - x (the
  // frame's width - 1: the template is symmetric about its centre); target t
  // of the mirror is target mirror_targets[t] of the face.
  torch::Tensor mirror_points_, mirror_sign_, mirror_offset_, mirror_targets_;
  torch::Tensor ctx_w0_, ctx_b0_, ctx_w1_, ctx_b1_;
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
// `decoupled` adds AdamW's decay (p *= 1 - lr * decoupled, before the step,
// as torch::optim::AdamW), which regularises where Adam's L2 term does not.
class FusedAdam {
 public:
  struct Options {
    double lr = 1e-3, beta1 = 0.9, beta2 = 0.999, eps = 1e-8, weight_decay = 0, decoupled = 0;
  };
  // Throws fxr::Error unless every parameter is a contiguous float tensor.
  FusedAdam(std::vector<torch::Tensor> params, const Options& o);
  void set_lr(double lr) { o_.lr = lr; }
  // Needs every gradient (after backward); leaves them zero. Throws fxr::Error
  // for a missing one (the parameters before it are already stepped).
  void step();
  void save(torch::serialize::OutputArchive& a) const;
  // Requires: the parameters in save()'s order. Throws fxr::Error when a saved
  // moment's shape differs.
  void load(torch::serialize::InputArchive& a);

 private:
  std::vector<torch::Tensor> params_, m_, v_;
  Options o_;
  int64_t step_ = 0;
};

// Each blendshape's mirror partner by name ("...Left" <-> "...Right"; itself
// when it has none, e.g. jawOpen; the points' are fxr::mirror_points()).
// Ensures: an involution (given distinct names).
std::vector<int64_t> mirror_targets(const std::vector<std::string>& names);

// The training loss (paper): w_all * MSE(all weights) + w_active * MSE(the
// weights whose truth is > 0; 0 when none is). Returns {loss, all, active}.
// Requires: pred and truth of one shape.
std::array<torch::Tensor, 3> loss_terms(const torch::Tensor& pred, const torch::Tensor& truth, double w_all,
                                        double w_active);
// The same loss for one rank's part of a batch split across ranks: sums over
// the part divided by the whole batch's count of weights (`entries`) and of
// active weights (`active`, taken as 1 when 0), so that the parts' losses and
// gradients add up to the whole batch's. Requires: entries > 0.
std::array<torch::Tensor, 3> loss_terms_part(const torch::Tensor& pred, const torch::Tensor& truth, double w_all,
                                             double w_active, double entries, double active);

// Predictions of `net` (in eval mode) for n contiguous landmark sets (n x
// kLandmarkFloats floats, read in place), in batches of 1024: n x k weights.
// Requires: k is the network's output count. Leaves `net` in eval mode.
std::vector<float> run_net(LandmarkNet& net, const float* landmarks, size_t n, size_t k);

}  // namespace fxr::train
