# The paper's training recipe (section 4.2) and networks, for comparison:
# `fxr train --config configs/train_paper.yaml`. fxr's measured recipe is
# configs/train.yaml (the built-in default); docs/training.md compares them.

variant: full
epochs: 30
batch: 16
lr: 5.0e-5
lr_schedule: step
lr_halve_every: 3
adam: {beta1: 0.5, beta2: 0.999, eps: 1.0e-10, weight_decay: 1.0e-7, decoupled_weight_decay: 0}
loss: {all: 1.0, active: 0.1}
noise_iod: 0
input: scaled            # the paper does not normalise beyond its 128 frame
output: {function: sigmoid, bias_at_mean: false}
regions: regions.yaml
network: {context: 0, symmetric: false}
