# fxr train configuration: every key, with its built-in default (the paper's
# recipe, section 4.2). `fxr train --config configs/train.yaml`; unknown keys
# are errors. Relative paths are relative to this file.

variant: full            # none | conv | full (--variant overrides)
epochs: 30
batch: 16
lr: 1.0e-3               # the paper: 5e-5, which leaves every variant at the mean-weights
                         # predictor after 30 epochs here (README, "Training"); 1e-3 is Adam's usual
lr_halve_every: 3        # the learning rate halves every this many epochs
adam: {beta1: 0.5, beta2: 0.999, eps: 1.0e-10, weight_decay: 1.0e-7}
loss:
  all: 1.0               # MSE over every weight
  active: 0.1            # MSE over the weights whose ground truth is > 0
noise_iod: 0.03          # Gaussian landmark noise before alignment, sigma as a fraction
                         # of the outer eye-corner distance; fresh every epoch, training
                         # split only (the design brief measured it to matter on real video)
landmarks: dataset       # dataset: the file's /landmarks (detector by default);
                         # projected: /landmarks_projected (for the domain study)
split: {val: 0.1, test: 0.1}   # fractions, by identity block (a test face is never trained on)
seed: 1
threads: 1               # torch threads; a batch of 16 is fastest on one
regions: regions.yaml    # landmark regions, groups and the target map
network:
  conv1: 32              # channels of the two per-region 1D convs
  conv2: 32
  kernel: 3
  hidden: 64             # region and group vectors
  head_hidden: 32        # each target's head (full)
  mlp_hidden: 256        # the shared MLP of none and conv
