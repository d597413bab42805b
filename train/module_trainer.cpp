// The image modules' trainer (train/image_module.hpp). Includes torch.
#include <torch/torch.h>

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numbers>
#include <numeric>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/parallel.hpp"
#include "core/progress.hpp"
#include "core/random.hpp"
#include "train/image_module.hpp"
#include "train/metrics.hpp"
#include "train/run_dir.hpp"
#include "train/trainer.hpp"

namespace fxr::train {
namespace {

namespace fs = std::filesystem;
namespace F = torch::nn::functional;

constexpr uint64_t kShuffleStream = 0x6d6f64756c65ULL;  // + epoch
constexpr uint64_t kAugmentStream = 0x61756730000ULL;   // + epoch
constexpr int kHidden = 64;
constexpr uint64_t kMemberSeedStride = 0x9e3779b97f4a7c15ULL;  // member k's seed: seed + k x this

// Four stride-2 3x3 convs (width, 2, 4, 4 x width channels) and two fully
// connected layers: ~1.7 M multiply-adds a 48 px crop at width 16, a
// fraction of a millisecond on one core.
struct CropNetImpl : torch::nn::Module {
  torch::nn::Conv2d c1{nullptr}, c2{nullptr}, c3{nullptr}, c4{nullptr};
  torch::nn::Linear f1{nullptr}, f2{nullptr};
  CropNetImpl(int size, int width, int targets) {
    auto conv = [](int in, int out) { return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, 3).stride(2).padding(1)); };
    c1 = register_module("c1", conv(1, width));
    c2 = register_module("c2", conv(width, 2 * width));
    c3 = register_module("c3", conv(2 * width, 4 * width));
    c4 = register_module("c4", conv(4 * width, 4 * width));
    int side = size;
    for (int l = 0; l < 4; ++l) side = (side - 1) / 2 + 1;
    f1 = register_module("f1", torch::nn::Linear(4 * width * side * side, kHidden));
    f2 = register_module("f2", torch::nn::Linear(kHidden, targets));
  }
  // LeakyReLU as the landmark network: with plain ReLU a small set's first
  // steps could silence every hidden unit and leave a constant.
  torch::Tensor forward(torch::Tensor x) {
    for (auto* c : {&c1, &c2, &c3, &c4}) x = torch::leaky_relu((*c)->forward(x), kLeakySlope);
    return torch::sigmoid(f2->forward(torch::leaky_relu(f1->forward(x.flatten(1)), kLeakySlope)));
  }
  // In module_onnx_bytes's order.
  std::vector<torch::Tensor> arrays() const { return {c1->weight, c1->bias, c2->weight, c2->bias, c3->weight, c3->bias,
                                                      c4->weight, c4->bias, f1->weight, f1->bias, f2->weight, f2->bias}; }
};
TORCH_MODULE(CropNet);

std::vector<float> values(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().contiguous().to(torch::kFloat);
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

// Crops [n,1,S,S] (grey / 255, or standardised as face::standardise_crop
// does) and their targets [n,T] for the samples.
std::pair<torch::Tensor, torch::Tensor> examples(const Dataset& d, size_t channel, const std::vector<size_t>& target_index,
                                                 const std::vector<size_t>& samples, bool standardised) {
  const auto s = static_cast<int64_t>(d.crop_size);
  const size_t px = size_t(s * s), c = d.crop_names.size();
  torch::Tensor x = torch::empty({static_cast<int64_t>(samples.size()), 1, s, s});
  torch::Tensor y = torch::empty({static_cast<int64_t>(samples.size()), static_cast<int64_t>(target_index.size())});
  float* xp = x.data_ptr<float>();
  float* yp = y.data_ptr<float>();
  for (size_t i = 0; i < samples.size(); ++i) {
    const uint8_t* crop = d.crops.data() + (samples[i] * c + channel) * px;
    if (standardised) {
      face::standardise_crop(crop, px, xp + i * px);
    } else {
      for (size_t j = 0; j < px; ++j) xp[i * px + j] = static_cast<float>(crop[j]) / 255.0f;
    }
    for (size_t t = 0; t < target_index.size(); ++t) yp[i * target_index.size() + t] = d.weights[samples[i] * d.targets + target_index[t]];
  }
  return {x, y};
}

// face::standardise_crop on [n,1,S,S] grey / 255.
torch::Tensor standardise(const torch::Tensor& x) {
  const torch::Tensor mean = x.mean({1, 2, 3}, true);
  const torch::Tensor sd = (x - mean).pow(2).mean({1, 2, 3}, true).sqrt().clamp_min(1.0 / 255);
  return (x - mean) / sd;
}

// What a real camera and face do that the renders may not: the alignment's
// jitter a frame's landmarks bring (small rotation, scale and shift), light
// falling across the face (a ramp of brightness in a random direction),
// contrast (gamma), defocus and sensor noise; and the mirror image where the
// module has one. Then standardised, as retarget reads a crop.
std::pair<torch::Tensor, torch::Tensor> augment(torch::Tensor x, torch::Tensor y, const ModuleSpec& spec, Rng& rng) {
  const int64_t n = x.size(0), side = x.size(3);
  torch::Tensor theta = torch::empty({n, 2, 3});
  auto th = theta.accessor<float, 3>();
  std::vector<int64_t> flip;
  torch::Tensor noise = torch::empty({n, 1, 1, 1}), gamma = torch::empty({n, 1, 1, 1});
  torch::Tensor ramp_u = torch::empty({n, 1, 1, 1}), ramp_v = torch::empty({n, 1, 1, 1});
  for (int64_t i = 0; i < n; ++i) {
    const double a = rng.uniform(-5.0, 5.0) * std::numbers::pi / 180, k = rng.uniform(0.94, 1.06);
    th[i][0][0] = static_cast<float>(k * std::cos(a));
    th[i][0][1] = static_cast<float>(-k * std::sin(a));
    th[i][1][0] = static_cast<float>(k * std::sin(a));
    th[i][1][1] = static_cast<float>(k * std::cos(a));
    th[i][0][2] = static_cast<float>(rng.uniform(-0.05, 0.05));
    th[i][1][2] = static_cast<float>(rng.uniform(-0.05, 0.05));
    noise[i] = rng.uniform(0.0, 0.04);
    gamma[i] = std::exp(rng.uniform(-0.5, 0.5));
    const double dir = rng.uniform(0.0, 2 * std::numbers::pi), amount = rng.uniform(0.0, 0.8);
    ramp_u[i] = amount * std::cos(dir);
    ramp_v[i] = amount * std::sin(dir);
    if (!spec.mirror.empty() && rng.uniform() < 0.5) flip.push_back(i);
  }
  const torch::Tensor grid = F::affine_grid(theta, x.sizes().vec(), false);
  x = F::grid_sample(x, grid, F::GridSampleFuncOptions().padding_mode(torch::kBorder).align_corners(false));
  const torch::Tensor coord = torch::linspace(-0.5, 0.5, side);
  x = x.clamp(1e-3, 1).pow(gamma) * (1 + ramp_u * coord.view({1, 1, 1, side}) + ramp_v * coord.view({1, 1, side, 1}));
  // Defocus: one Gaussian of sigma 0-1.2 px for the batch.
  const double sigma = rng.uniform(0.0, 1.2);
  if (sigma > 0.3) {
    const torch::Tensor t = torch::arange(-2, 3).to(torch::kFloat);
    torch::Tensor g1 = torch::exp(-t * t / (2 * sigma * sigma));
    g1 = g1 / g1.sum();
    x = F::conv2d(F::pad(x, F::PadFuncOptions({2, 2, 2, 2}).mode(torch::kReplicate)), (g1.view({5, 1}) * g1.view({1, 5})).view({1, 1, 5, 5}));
  }
  torch::Tensor gauss = torch::empty_like(x);
  float* g = gauss.data_ptr<float>();
  for (int64_t j = 0; j < gauss.numel(); ++j) g[j] = static_cast<float>(rng.normal());
  x = standardise(x + gauss * noise);
  if (!flip.empty()) {
    const torch::Tensor idx = torch::tensor(flip);
    std::vector<int64_t> perm(spec.mirror.begin(), spec.mirror.end());
    x.index_put_({idx}, x.index_select(0, idx).flip({3}));
    y.index_put_({idx}, y.index_select(0, idx).index_select(1, torch::tensor(perm)));
  }
  return {x, y};
}

// One member's training: its best epoch by validation loss, and its losses.
struct Member {
  std::vector<std::vector<float>> arrays;  // CropNet::arrays() at the best epoch
  int best_epoch = 0;
  std::vector<double> train_loss, val_loss;
};

struct Examples {
  const torch::Tensor &train_x, &train_y, &val_x, &val_y;  // val standardised; train augmented per batch
};

Member train_member(const Examples& ex, const ModuleSpec& spec, const ModuleTrainOptions& o, int crop_size, int t, int k,
                    std::mutex& torch_rng, Progress* progress) {
  // Member 0 is the single network of the same seed; the others start
  // from other weights and see other batches and augmentations.
  const uint64_t seed = o.seed + static_cast<uint64_t>(k) * kMemberSeedStride;
  const std::string who = o.members > 1 ? " member " + std::to_string(k + 1) + "/" + std::to_string(o.members) : "";
  CropNet net{nullptr};
  {
    // torch's generator is the process's: one member at a time draws from it.
    const std::lock_guard lock(torch_rng);
    torch::manual_seed(seed);  // the layers' initial weights
    net = CropNet(crop_size, o.width, t);
  }
  {
    // The output starts at the targets' training mean (a puff is rare: 0.5
    // would be far from most crops' truth).
    torch::NoGradGuard no_grad;
    const torch::Tensor mean = ex.train_y.mean(0).clamp(1e-3, 1 - 1e-3);
    net->f2->bias.copy_(torch::log(mean / (1 - mean)));
  }
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(o.lr));
  const auto n = ex.train_x.size(0);
  const int64_t batches = (n + o.batch - 1) / o.batch;
  Member m;
  std::vector<torch::Tensor> best;
  double best_val = 1e300;
  for (int epoch = 0; epoch < o.epochs; ++epoch) {
    // Cosine from lr to 0 over the run.
    const double lr = 0.5 * o.lr * (1 + std::cos(std::numbers::pi * epoch / o.epochs));
    static_cast<torch::optim::AdamOptions&>(adam.param_groups()[0].options()).lr(lr);
    std::vector<int64_t> order(static_cast<size_t>(n));
    std::iota(order.begin(), order.end(), 0);
    Rng shuffle(seed, kShuffleStream + static_cast<uint64_t>(epoch));
    shuffle.shuffle(order);
    Rng rng(seed, kAugmentStream + static_cast<uint64_t>(epoch));
    net->train();
    double total = 0;
    for (int64_t b = 0; b < batches; ++b) {
      const int64_t lo = b * o.batch, hi = std::min(n, lo + o.batch);
      const torch::Tensor idx = torch::tensor(std::vector<int64_t>(order.begin() + lo, order.begin() + hi));
      auto [x, y] = augment(ex.train_x.index_select(0, idx), ex.train_y.index_select(0, idx), spec, rng);
      const torch::Tensor loss = F::mse_loss(net->forward(x), y);
      adam.zero_grad();
      loss.backward();
      adam.step();
      total += loss.item<double>() * static_cast<double>(hi - lo);
      if (progress) progress->advance();
    }
    net->eval();
    torch::NoGradGuard no_grad;
    const double val = F::mse_loss(net->forward(ex.val_x), ex.val_y).item<double>();
    m.train_loss.push_back(total / static_cast<double>(n));
    m.val_loss.push_back(val);
    if (val < best_val) {
      best_val = val;
      m.best_epoch = epoch + 1;
      best.clear();
      for (const auto& a : net->arrays()) best.push_back(a.detach().clone());
    }
    if (o.quiet) continue;
    spdlog::info("train-module {}{}: epoch {}/{} train {:.5f} val {:.5f}{}", spec.name, who, epoch + 1, o.epochs,
                 m.train_loss.back(), val, m.best_epoch == epoch + 1 ? " (best)" : "");
  }
  for (const auto& a : best) m.arrays.push_back(values(a));
  return m;
}

}  // namespace

ModuleReport train_module(const ModuleTrainOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  const ModuleSpec& spec = module_spec(o.module);
  if (!fs::exists(o.model_dir / "model.json")) {
    throw Error(o.model_dir.string() + ": no model.json (--model: the landmark model's folder the module joins)");
  }
  if (o.epochs < 1 || o.batch < 1 || o.width < 2 || o.members < 1 || !(o.lr > 0)) {
    throw Error("train-module: epochs, batch, width, members and lr must be positive");
  }
  const Model model(o.model_dir);
  const Dataset d = read_dataset(o.data);
  // Each of the module's crops, with its targets: one set of examples.
  std::vector<size_t> channels;
  std::vector<std::vector<size_t>> target_index;
  for (size_t c = 0; c < spec.crops.size(); ++c) {
    const std::string crop = face::crop_name(spec.crops[c]);
    const auto ch = std::find(d.crop_names.begin(), d.crop_names.end(), crop);
    if (ch == d.crop_names.end()) {
      throw Error(o.data.string() + ": no " + crop + " crops for the " + spec.name + " module (fxr datagen --crops " +
                  spec.crop_list + ")");
    }
    channels.push_back(static_cast<size_t>(ch - d.crop_names.begin()));
    target_index.emplace_back();
    for (const auto& name : spec.targets[c]) {
      const auto it = std::find(d.blendshape_names.begin(), d.blendshape_names.end(), name);
      if (it == d.blendshape_names.end()) throw Error(o.data.string() + ": no blendshape " + name + " for the " + spec.name + " module");
      target_index.back().push_back(static_cast<size_t>(it - d.blendshape_names.begin()));
    }
  }
  if (d.character != model.character_record()) {
    throw Error(o.data.string() + ": crops of character " + d.character + ", but " + o.model_dir.string() +
                " was trained on " + model.character_record());
  }
  const face::AlignmentTemplate tmpl = dataset_template(d);
  for (size_t j = 0; j < kNumLandmarks; ++j) {
    if ((tmpl.points[j] - model.alignment().points[j]).norm() > 1e-3f) {
      throw Error(o.data.string() + ": its alignment template is not " + o.model_dir.string() + "'s (another size or margin)");
    }
  }
  TrainConfig split_cfg = default_train_config();
  split_cfg.seed = o.seed;
  const Split split = make_split(d, split_cfg);
  auto all_crops = [&](const std::vector<size_t>& samples, bool standardised) {
    std::vector<torch::Tensor> xs, ys;
    for (size_t c = 0; c < channels.size(); ++c) {
      auto [x, y] = examples(d, channels[c], target_index[c], samples, standardised);
      xs.push_back(x);
      ys.push_back(y);
    }
    return std::pair{torch::cat(xs), torch::cat(ys)};
  };
  const auto [train_x, train_y] = all_crops(split.train, false);
  const auto [val_x, val_y] = all_crops(split.val, true);
  const auto t = static_cast<int>(spec.outputs());

  ModuleReport report;
  report.train_samples = static_cast<size_t>(train_x.size(0));
  report.test_samples = split.test.size();
  report.train_loss.assign(size_t(o.epochs), 0.0);
  report.val_loss.assign(size_t(o.epochs), 0.0);
  const int64_t batches = (train_x.size(0) + o.batch - 1) / o.batch;
  std::unique_ptr<Progress> progress;
  if (!o.quiet) progress = std::make_unique<Progress>("train-module " + spec.name, size_t(o.members * o.epochs * batches));
  // Members train side by side, each on one thread (at this size one
  // network gains little from a second core: 1.0 core busy on average), so
  // a member's arithmetic, and its bytes, are the same however many run.
  // All of them at once, even past the cores: three on two cores share them,
  // where two at a time left the third to train alone on one (the sneer's
  // 30k set, 1 epoch: 34-36 s -> 31-32 s on 2 cores).
  std::vector<Member> members(size_t(o.members));
  {
    // The caller's torch threads come back however the members end.
    struct RestoreThreads {
      int n;
      ~RestoreThreads() { torch::set_num_threads(n); }
    } restore{torch::get_num_threads()};
    torch::set_num_threads(1);
    std::mutex torch_rng;
    WorkerPool pool(static_cast<unsigned>(o.members));
    pool.parallel_for(size_t(o.members), [&](size_t k) {
      torch::set_num_threads(1);  // this thread's OpenMP setting
      members[k] = train_member({train_x, train_y, val_x, val_y}, spec, o, static_cast<int>(d.crop_size), t, static_cast<int>(k),
                                torch_rng, progress.get());
    });
  }
  std::vector<std::vector<std::vector<float>>> arrays;
  for (const Member& m : members) {
    report.best_epochs.push_back(m.best_epoch);
    for (const auto& a : m.arrays) report.parameters += static_cast<int64_t>(a.size());
    arrays.push_back(m.arrays);
    for (int e = 0; e < o.epochs; ++e) {
      report.train_loss[size_t(e)] += m.train_loss[size_t(e)] / o.members;
      report.val_loss[size_t(e)] += m.val_loss[size_t(e)] / o.members;
    }
  }
  if (progress) progress->finish();

  const fs::path file = module_file(o.model_dir, spec.name);
  write_file_atomic(file, module_onnx_bytes(spec, static_cast<int>(d.crop_size), o.width, arrays,
                                            {{"character", d.character}, {"dataset", o.data.filename().string()},
                                             {"seed", std::to_string(o.seed)}}));
  // The test split through the file retarget runs, mirror averaged as it
  // reads (per target, crop-major): each crop kind's test crops and truth,
  // gathered once for the file and each member.
  const size_t px = size_t(d.crop_size * d.crop_size);
  std::vector<std::vector<uint8_t>> test_crops(channels.size(), std::vector<uint8_t>(split.test.size() * px));
  std::vector<std::vector<float>> truth(channels.size(), std::vector<float>(split.test.size() * size_t(t)));
  for (size_t c = 0; c < channels.size(); ++c) {
    for (size_t i = 0; i < split.test.size(); ++i) {
      std::copy_n(d.crops.data() + (split.test[i] * d.crop_names.size() + channels[c]) * px, px, test_crops[c].data() + i * px);
      for (size_t k = 0; k < size_t(t); ++k) truth[c][i * size_t(t) + k] = d.weights[split.test[i] * d.targets + target_index[c][k]];
    }
  }
  auto test_r2 = [&](const ImageModule& m) {
    std::vector<double> out;
    for (size_t c = 0; c < channels.size(); ++c) {
      const std::vector<double> r2 = weight_errors(truth[c], m.read(test_crops[c].data(), split.test.size()), size_t(t)).per_target_r2;
      out.insert(out.end(), r2.begin(), r2.end());
    }
    return out;
  };
  auto r2_json = [&](const std::vector<double>& r2) {
    nlohmann::json j = nlohmann::json::object();
    size_t i = 0;
    for (const auto& crop : spec.targets) {
      for (const auto& name : crop) {
        j[name] = std::isfinite(r2[i]) ? nlohmann::json(r2[i]) : nlohmann::json();
        ++i;
      }
    }
    return j;
  };
  report.test_r2 = test_r2(ImageModule(file, spec.name, d.character, ""));
  // Each member alone, to show what averaging them gives.
  nlohmann::json member_r2 = nlohmann::json::array();
  if (o.members > 1) {
    for (const auto& member : arrays) {
      const std::string bytes = module_onnx_bytes(spec, static_cast<int>(d.crop_size), o.width, {member}, {{"character", d.character}});
      report.member_test_r2.push_back(test_r2(ImageModule::from_bytes(bytes, spec.name, d.character)));
      member_r2.push_back(r2_json(report.member_test_r2.back()));
    }
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::vector<std::string> crops;
  for (face::CropKind k : spec.crops) crops.push_back(face::crop_name(k));
  const nlohmann::json j{{"module", spec.name}, {"crops", crops}, {"crop_size", d.crop_size}, {"targets", spec.targets},
                         {"dataset", o.data.string()}, {"character", d.character}, {"epochs", o.epochs},
                         {"batch", o.batch}, {"width", o.width}, {"members", o.members}, {"lr", o.lr}, {"seed", o.seed},
                         {"parameters", report.parameters}, {"train_samples", report.train_samples},
                         {"test_samples", report.test_samples}, {"test_index", split.test},
                         {"best_epochs", report.best_epochs},
                         {"train_loss", report.train_loss}, {"val_loss", report.val_loss}, {"test_r2", r2_json(report.test_r2)},
                         {"member_test_r2", member_r2},
                         {"seconds", report.seconds}};
  write_file_atomic(o.model_dir / ("module_" + spec.name + ".json"), j.dump(2) + "\n");
  std::vector<EpochLog> log;
  for (size_t e = 0; e < report.train_loss.size(); ++e) {
    EpochLog l;
    l.epoch = static_cast<int>(e + 1);
    l.loss = report.train_loss[e];
    l.val_loss = report.val_loss[e];
    log.push_back(l);
  }
  std::string title = spec.name + " module: train (solid) and val (dashed) loss";
  if (o.members > 1) title += ", the mean of its " + std::to_string(o.members) + " members'";
  write_curves(o.model_dir / ("module_" + spec.name + ".png"), log, title, "MSE");
  return report;
}

}  // namespace fxr::train
