# fxr train configuration: every key, with its built-in default (fxr's
# measured recipe; docs/method.md, "Trainer and fxr's recipe"). `fxr train --config configs/train.yaml`;
# unknown keys are errors. Relative paths are relative to this file. The
# paper's recipe (section 4.2) is configs/train_paper.yaml.

variant: full            # none | conv | full (--variant overrides)
epochs: 25
batch: 128               # the paper: 16 (noisier steps, 3x slower here, worse test error)
accumulate: 1            # parts of `batch` samples summed per step: a step of N ranks on one process
lr: 1.0e-3
lr_schedule: cosine      # cosine (lr -> 0 over the epochs) | step (halve every lr_halve_every)
lr_halve_every: 3        # step only
adam:
  beta1: 0.9             # the paper: 0.5
  beta2: 0.999
  eps: 1.0e-8            # the paper: 1e-10
  weight_decay: 0        # L2 through the gradient, as the paper (1e-7)
  decoupled_weight_decay: 0.3   # AdamW's decay (p *= 1 - lr x this each step): the
                         # regulariser that helped most (test MSE 0.01462 -> 0.01415, detector set)
loss:
  all: 1.0               # MSE over every weight
  active: 0.0            # MSE over the weights whose ground truth is > 0 (the paper: 0.1;
                         # it biases every inactive target upwards: test MSE 0.0149 -> 0.0182)
noise_iod: 0             # Gaussian landmark noise, sigma as a fraction of the outer
                         # eye-corner distance, fresh every epoch, training split only
                         # (detector landmarks are noisy already: 0.03 costs 9% test MSE)
landmarks: dataset       # dataset: the file's /landmarks (detector by default);
                         # projected: /landmarks_projected (exact mesh points);
                         # mapped: projected points in the detector's conventions
                         # (needs conventions:), with fresh detector-like noise every epoch
# conventions: conventions.json   # fxr conventions fit (landmarks: mapped; other sources keep it for --refine map)
conventions_noise: 0.5   # mapped: scale of the conventions' residual noise (1: as fitted; 0.5 read
                         # real footage best: docs/training.md, "Landmark sources")
input: standardise       # standardise: minus the training split's mean, over its std, per
                         # coordinate (stored in the model and its ONNX graph); scaled: the
                         # 128 frame to [-1,1], as before (the paper does not say)
output:
  function: linear       # linear: clamped to [0,1] when predicting (an inactive target reads
                         # exactly 0) | sigmoid (the paper)
  bias_at_mean: true     # last biases start at each target's training mean (its logit for
                         # the sigmoid): the network starts as the mean-weights predictor
split: {val: 0.1, test: 0.1}   # fractions, by identity block (a test face is never trained on)
seed: 1
threads: 1               # torch threads; one is fastest at this size
regions: regions.yaml    # landmark regions, groups and the target map
network:
  conv1: 32              # channels of the two per-region 1D convs
  conv2: 32
  kernel: 3
  hidden: 64             # region and group vectors
  head_hidden: 32        # each target's head (full)
  mlp_hidden: 256        # the shared MLP of none and conv
  context: 128           # conv, full: a vector from all 68 points joins each head (full) or
                         # the shared MLP (conv); 0: the paper's networks (regions only)
  symmetric: true        # mean of the network on the face and on its mirror image (left
                         # and right swapped back); false: the paper's
