#pragma once
// The training configuration (configs/train.yaml documents every key; the
// struct's defaults are the built-in defaults, the best measured recipe).
// One list of settings (for_each_setting) drives parsing, the run's cache key
// and the record in model.json, so a new key is added in one place.
#include <cstdint>
#include <filesystem>
#include <string>

#include "train/variant.hpp"

namespace fxr::train {

// What the network is trained on: the dataset's /landmarks (detector points
// in a default dataset), its /landmarks_projected (exact mesh points), or the
// projected points mapped into the detector's conventions (conventions.hpp).
enum class LandmarkSource { Dataset, Projected, Mapped };
LandmarkSource parse_landmark_source(const std::string& name);
std::string landmark_source_name(LandmarkSource s);

// How landmarks are normalised before the first layer: standardise (minus
// the training split's mean, over its per-coordinate std) or scaled (the
// paper's frame mapped to [-1,1]: minus the centre, over half the size).
enum class InputNorm { Standardise, Scaled };
InputNorm parse_input_norm(const std::string& name);
std::string input_norm_name(InputNorm n);

// How the learning rate falls: halving every lr_halve_every epochs (the
// paper), or a cosine from lr to 0 over the run's epochs.
enum class LrSchedule { Step, Cosine };
LrSchedule parse_lr_schedule(const std::string& name);
std::string lr_schedule_name(LrSchedule s);

// The defaults are fxr's measured recipe (docs/method.md); the paper's
// is configs/train_paper.yaml.
struct TrainConfig {
  Variant variant = Variant::Full;
  int epochs = 25;
  int batch = 128;       // samples per step (per rank when distributed)
  // A step sums the gradients of this many parts of `batch` samples each, in
  // order (gradient accumulation): one process then takes the steps a run on
  // as many ranks takes, bit for bit.
  int accumulate = 1;
  double lr = 1e-3;
  LrSchedule lr_schedule = LrSchedule::Cosine;
  int lr_halve_every = 3;  // step: lr *= 0.5 every this many epochs
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-8, weight_decay = 0;  // Adam; weight_decay: L2, as the paper
  double decoupled_weight_decay = 0.3;  // AdamW's (network.hpp, FusedAdam)
  double loss_all = 1.0, loss_active = 0;  // MSE(all) and MSE(entries with truth > 0)
  double noise_iod = 0;  // landmark noise sigma, fraction of the outer eye-corner distance
  LandmarkSource landmarks = LandmarkSource::Dataset;
  std::filesystem::path conventions;  // landmarks: mapped (fxr conventions fit); other sources keep it for refinement
  double conventions_noise = 0.5;     // scale of the conventions' residual noise (docs/training.md: real footage)
  InputNorm input = InputNorm::Standardise;
  Output output = Output::Linear;
  bool output_bias_mean = true;       // last biases at the targets' training mean
  double val_fraction = 0.1, test_fraction = 0.1;
  uint64_t seed = 1;
  int threads = 1;  // torch intra-op threads: a small batch is fastest on one
  std::filesystem::path regions = "configs/regions.yaml";
  NetworkSizes sizes;
  std::string source_text;  // the YAML as given
};

// Calls f(key, member, keyed) for every setting, in file order; `key` is the
// YAML path ("adam.beta1"), `keyed` whether it changes a run's result (a
// resumed run must match in every keyed setting; paths are keyed by content
// elsewhere).
template <typename C, typename F>
void for_each_setting(C& c, F&& f) {
  f("variant", c.variant, true);
  f("epochs", c.epochs, false);
  f("batch", c.batch, true);
  // Keyed by the trainer, with the ranks, as the number of parts of a step.
  f("accumulate", c.accumulate, false);
  f("lr", c.lr, true);
  f("lr_schedule", c.lr_schedule, true);
  f("lr_halve_every", c.lr_halve_every, true);
  f("adam.beta1", c.beta1, true);
  f("adam.beta2", c.beta2, true);
  f("adam.eps", c.eps, true);
  f("adam.weight_decay", c.weight_decay, true);
  f("adam.decoupled_weight_decay", c.decoupled_weight_decay, true);
  f("loss.all", c.loss_all, true);
  f("loss.active", c.loss_active, true);
  f("noise_iod", c.noise_iod, true);
  f("landmarks", c.landmarks, true);
  f("conventions", c.conventions, false);
  f("conventions_noise", c.conventions_noise, true);
  f("input", c.input, true);
  f("output.function", c.output, true);
  f("output.bias_at_mean", c.output_bias_mean, true);
  f("split.val", c.val_fraction, true);
  f("split.test", c.test_fraction, true);
  f("seed", c.seed, true);
  f("threads", c.threads, false);
  f("regions", c.regions, false);
  f("network.conv1", c.sizes.conv1, true);
  f("network.conv2", c.sizes.conv2, true);
  f("network.kernel", c.sizes.kernel, true);
  f("network.hidden", c.sizes.hidden, true);
  f("network.head_hidden", c.sizes.head_hidden, true);
  f("network.mlp_hidden", c.sizes.mlp_hidden, true);
  f("network.context", c.sizes.context, true);
  f("network.symmetric", c.sizes.symmetric, true);
}

TrainConfig default_train_config();
// Unknown keys and bad values are one error naming the file and key.
// Relative paths are relative to the file's folder (base_dir).
TrainConfig load_train_config(const std::filesystem::path& file);
TrainConfig parse_train_config(const std::string& text, const std::string& name, const std::filesystem::path& base_dir);
void validate(const TrainConfig& c);
// What is wrong with network sizes ("" when nothing): widths in [1, kMaxWidth],
// an odd kernel up to 15, a context in [0, kMaxWidth]. Configs and model.json.
inline constexpr int kMaxWidth = 4096;
std::string sizes_problem(const NetworkSizes& s);
// Every keyed setting as text (and the epochs, when the schedule depends on
// them): equal strings, equal runs given equal files.
std::string settings_key(const TrainConfig& c);
// The learning rate of a 0-based epoch.
double learning_rate(const TrainConfig& c, int epoch);
// The training loss in words, for the loss curves' axis.
std::string loss_label(const TrainConfig& c);

}  // namespace fxr::train
