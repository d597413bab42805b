#include "train/trainer.hpp"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/hash.hpp"
#include "core/resources.hpp"
#include "core/progress.hpp"
#include "core/random.hpp"
#include "train/conventions.hpp"
#include "train/distributed.hpp"
#include "train/inputs.hpp"
#include "train/network.hpp"
#include "train/run_dir.hpp"

namespace fxr::train {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

constexpr uint64_t kSplitStream = 0x5b17, kShuffleStream = 1ULL << 40, kNoiseStream = 1ULL << 41;
// A step of several parts draws each part's noise from its own stream, so a
// rank prepares its part alone (and one process accumulating draws the same).
constexpr uint64_t kPartNoiseStream = 1ULL << 44;

torch::Tensor view(const std::vector<float>& v, size_t offset, std::vector<int64_t> shape) {
  return torch::from_blob(const_cast<float*>(v.data() + offset), shape, torch::kFloat);
}

}  // namespace

Split make_split(const Dataset& d, const TrainConfig& cfg) {
  // Units are identity blocks, so no test face was seen in training; with one
  // identity for all (sigma 0) a block is still a run of consecutive samples.
  const size_t every = identity_block(d);
  const size_t units = (d.count + every - 1) / every;
  std::vector<size_t> order(units);
  std::iota(order.begin(), order.end(), 0);
  Rng rng(cfg.seed, kSplitStream);
  rng.shuffle(order);
  const auto n_val = static_cast<size_t>(std::max(1.0, std::round(cfg.val_fraction * static_cast<double>(units))));
  const auto n_test = static_cast<size_t>(std::max(1.0, std::round(cfg.test_fraction * static_cast<double>(units))));
  if (units < n_val + n_test + 1) {
    throw Error("train: " + std::to_string(d.count) + " samples are too few to split into train, val and test");
  }
  std::vector<int> role(units, 0);
  for (size_t u = 0; u < n_val; ++u) role[order[u]] = 1;
  for (size_t u = n_val; u < n_val + n_test; ++u) role[order[u]] = 2;
  Split s;
  for (size_t i = 0; i < d.count; ++i) {
    const int r = role[i / every];
    (r == 0 ? s.train : r == 1 ? s.val : s.test).push_back(i);
  }
  return s;
}

namespace {

// Rows of `v` (per-sample width `w`) for the samples.
std::vector<float> rows_of(const std::vector<float>& v, const std::vector<size_t>& samples, size_t w) {
  std::vector<float> out(samples.size() * w);
  for (size_t s = 0; s < samples.size(); ++s) std::copy_n(&v[samples[s] * w], w, &out[s * w]);
  return out;
}

// Everything one run needs, read and checked before any training.
struct RunSetup {
  Dataset data;
  std::string regions_text, data_hash, key;
  RegionMap regions;
  face::AlignmentTemplate tmpl;
  std::unique_ptr<Conventions> conventions;
  std::unique_ptr<RunInputs> inputs;
  Split split;
};

RunSetup set_up(const TrainConfig& cfg, const TrainOptions& opts) {
  RunSetup r;
  r.data = read_dataset(opts.data);
  const Dataset& d = r.data;
  r.regions_text = read_file(resource_path(cfg.regions));
  r.regions = parse_region_map(r.regions_text, cfg.regions.filename().string(), d.blendshape_names);
  const bool dataset_points = cfg.landmarks == LandmarkSource::Dataset;
  check_finite(dataset_points ? d.landmarks : d.landmarks_projected,
               opts.data.string() + (dataset_points ? ": /landmarks" : ": /landmarks_projected"), kLandmarkFloats);
  check_finite(d.weights, opts.data.string() + ": /weights", d.targets);
  r.tmpl = dataset_template(d);
  if (cfg.sizes.symmetric) {
    // The mirror image is x -> size - 1 - x with left and right swapped:
    // the template must be its own mirror image.
    const auto& mp = mirror_points();
    for (size_t j = 0; j < 68; ++j) {
      const face::Vec2 a = r.tmpl.points[j], b = r.tmpl.points[static_cast<size_t>(mp[j])];
      if (std::abs(a.x() + b.x() - static_cast<float>(r.tmpl.size - 1)) > 0.5f || std::abs(a.y() - b.y()) > 0.5f) {
        throw Error(opts.data.string() + ": its alignment template is not left-right symmetric; set network.symmetric: false");
      }
    }
  }
  r.data_hash = hex(fnv1a(read_file(opts.data)));
  r.key = settings_key(cfg) + r.regions_text;
  // Mapped points are made through the conventions; a run of another source
  // given them keeps them only for retarget's refinement (its inputs are
  // the dataset's or the projected points, as without them).
  if (cfg.landmarks == LandmarkSource::Mapped || !cfg.conventions.empty()) {
    r.conventions = std::make_unique<Conventions>(Conventions::load(cfg.conventions));
    r.conventions->check_dataset(d, opts.data.string());
    r.key += "|conventions=" + r.conventions->fingerprint();
  }
  r.key = hex(fnv1a(r.key));
  r.inputs = std::make_unique<RunInputs>(d, cfg, r.tmpl, r.conventions.get());
  r.split = make_split(d, cfg);
  return r;
}

// Rank 0's RunStart on every rank; rank 0's refusal ends the others with
// its reason.
RunStart share_start(ProcessGroup& group, const std::function<RunStart()>& open) {
  std::string status;
  RunStart s;
  if (group.rank() == 0) {
    try {
      s = open();
    } catch (const Error& e) {
      status = e.what();
      group.broadcast(status);
      throw;
    }
    status = "ok";
    group.broadcast(status);
  } else {
    group.broadcast(status);
    if (status != "ok") {
      throw Error("rank " + std::to_string(group.rank()) + " of " + std::to_string(group.world()) +
                  ": rank 0 refused the run: " + status);
    }
  }
  std::string meta = s.meta.is_null() ? "" : s.meta.dump();
  group.broadcast(meta);
  if (!meta.empty()) s.meta = json::parse(meta);
  return s;
}

// Sums the ranks' gradients and losses in rank order, in place (a parameter
// without a gradient, on a rank with no samples in the step, adds zero): then
// every rank holds the global batch's gradient and loss, the same bits as one
// process accumulating the ranks' parts in order.
void sum_over_ranks(ProcessGroup& group, const std::vector<torch::Tensor>& params, std::array<float, 3>& losses,
                    std::vector<float>& flat) {
  size_t o = 0;
  for (const auto& p : params) {
    const auto n = static_cast<size_t>(p.numel());
    const torch::Tensor& g = p.grad();
    if (g.defined()) {
      std::copy_n(g.contiguous().data_ptr<float>(), n, &flat[o]);
    } else {
      std::fill_n(&flat[o], n, 0.f);
    }
    o += n;
  }
  for (size_t i = 0; i < 3; ++i) flat[o + i] = losses[i];
  group.sum_in_rank_order(flat);
  o = 0;
  torch::NoGradGuard no_grad;
  for (auto p : params) {
    const auto n = p.numel();
    if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
    p.mutable_grad().copy_(torch::from_blob(&flat[o], p.sizes(), torch::kFloat));
    o += static_cast<size_t>(n);
  }
  for (size_t i = 0; i < 3; ++i) losses[i] = flat[o + i];
}

// One run in progress. The constructor reads, checks and (rank 0) opens the
// run directory and brings every rank to the same starting state; run() then
// trains epoch by epoch and tests the best model.
class Training {
 public:
  Training(const TrainConfig& cfg, const TrainOptions& opts)
      : cfg_(cfg), opts_(opts), group_(join(cfg, opts)), rank_(group_ ? group_->rank() : 0),
        ranks_(group_ ? group_->world() : 1), writer_(rank_ == 0), files_{opts.out}, setup_(set_up(cfg, opts)),
        d_(setup_.data), split_(setup_.split), k_(d_.targets), variant_(variant_name(cfg.variant)),
        character_(writer_ ? run_character(opts, d_) : fs::path()),
        // A step is `parts` slices of `batch` samples, summed in order: one per
        // rank, or accumulated on one process. Another count is another run; the
        // same count is the same run either way (a run may resume on the other).
        parts_(ranks_ * cfg.accumulate),
        key_(parts_ > 1 ? hex(fnv1a(setup_.key + "|parts=" + std::to_string(parts_))) : setup_.key) {
    open();
  }

  TrainReport run() {
    const size_t n_train = split_.train.size();
    x_.resize(n_train * kLandmarkFloats);
    y_.resize(n_train * k_);
    if (writer_) {
      val_x_ = setup_.inputs->evaluation(split_.val, kValStream);
      val_truth_ = rows_of(d_.weights, split_.val, k_);
    }
    params_ = net_->parameters();
    if (group_) {
      size_t n = 3;
      for (const auto& p : params_) n += static_cast<size_t>(p.numel());
      flat_.resize(n);
    }
    for (int epoch = static_cast<int>(report_.log.size()); epoch < cfg_.epochs; ++epoch) {
      const double sync_per_step = run_epoch(epoch);
      if (!writer_) continue;
      validation(report_.log.back(), sync_per_step);
      checkpoint(report_.log.back());
    }
    if (writer_) write_test_metrics();
    return report_;
  }

 private:
  // Checks the config, then (with --distributed) meets the other ranks.
  static std::unique_ptr<ProcessGroup> join(const TrainConfig& cfg, const TrainOptions& opts) {
    ::fxr::train::validate(cfg);
    if (opts.distributed && cfg.accumulate > 1) {
      throw Error("train: accumulate: " + std::to_string(cfg.accumulate) +
                  " with --distributed: each rank's slice is one part of a step (the global batch is batch x ranks); "
                  "set accumulate: 1");
    }
    if (!opts.distributed) return nullptr;
    const Rendezvous r = rendezvous_from(process_env());
    if (r.rank == 0) spdlog::info("train: {} ranks meet at {}:{} (from {})", r.world, r.addr, r.port, r.source);
    return std::make_unique<ProcessGroup>(r, std::chrono::seconds(opts.timeout_s));
  }

  // Rank 0 checks the run directory (new, or resumed); every rank then holds
  // its verdict, its model.json, and the network and Adam state to start from.
  void open() {
    auto open_dir = [&] { return open_run(files_, opts_, variant_, setup_.data_hash, key_, parts_); };
    RunStart start = group_ ? share_start(*group_, open_dir) : open_dir();
    meta_ = start.meta;
    const bool exists = !meta_.is_null();

    torch::set_num_threads(cfg_.threads);
    net_ = LandmarkNet(cfg_.variant, setup_.regions, cfg_.sizes, cfg_.output, static_cast<int>(d_.align_size));
    net_->initialise(cfg_.seed);
    // The input statistics and the starting output are the training split's.
    in_mean_.assign(kLandmarkFloats, 0.5f * static_cast<float>(d_.align_size));
    in_std_.assign(kLandmarkFloats, in_mean_[0]);
    if (cfg_.input == InputNorm::Standardise) setup_.inputs->statistics(split_.train, in_mean_, in_std_);
    net_->set_input_statistics(in_mean_, in_std_);
    if (cfg_.output_bias_mean) {
      // Accumulated in float, not with mean_weights(): the last bit of the
      // starting bias changes every trained run's bytes and figures.
      std::vector<float> weight_mean(k_, 0.f);
      for (size_t i : split_.train)
        for (size_t t = 0; t < k_; ++t) weight_mean[t] += d_.weights[i * k_ + t] / static_cast<float>(split_.train.size());
      net_->set_output_bias(weight_mean);
    }

    adam_ = std::make_unique<FusedAdam>(net_->parameters(), FusedAdam::Options{cfg_.lr, cfg_.beta1, cfg_.beta2, cfg_.eps,
                                                                             cfg_.weight_decay, cfg_.decoupled_weight_decay});
    report_.rank = rank_;
    report_.ranks = ranks_;
    report_.parameters = net_->parameter_count();
    if (exists) {
      report_.log = log_from(meta_.at("log"));
      report_.best_epoch = whole_number(meta_.at("best_epoch"), files_.model().string() + ": best_epoch", 0, 1 << 30);
      best_val_ = meta_.at("best_val_loss");
      report_.train_seconds = meta_.at("train_seconds");
      checkpoints_ = checkpoint_hashes_from(meta_, files_.model());
    }
    // Every rank starts from rank 0's state, resumed or new.
    if (group_) {
      std::string state = writer_ ? state_bytes(net_, *adam_) : "";
      if (writer_ && !start.state.empty()) state = start.state;
      group_->broadcast(state);
      if (!writer_) load_state(state, files_.last(), variant_, net_, *adam_);
    }
    if (writer_ && !start.state.empty()) load_state(start.state, files_.last(), variant_, net_, *adam_);
    if (writer_ && !exists) {
      write_json(files_.split(), {{"train", split_.train}, {"val", split_.val}, {"test", split_.test}});
      if (setup_.conventions) setup_.conventions->save(files_.conventions());
      write_meta();
    }
  }

  void write_meta() {
    meta_ = {{"format", kRunFormat},
             {"fxr_version", FXR_VERSION},
             {"variant", variant_},
             {"output", output_name(cfg_.output)},
             {"blendshape_names", d_.blendshape_names},
             {"regions_yaml", setup_.regions_text},
             {"network", sizes_json(cfg_.sizes)},
             {"parameters", report_.parameters},
             {"alignment", template_json(setup_.tmpl)},
             {"input", {{"normalisation", input_norm_name(cfg_.input)}, {"mean", in_mean_}, {"std", in_std_}}},
             {"landmarks", landmark_source_name(cfg_.landmarks)},
             {"conventions", setup_.conventions ? json(files_.conventions().filename().string()) : json()},
             {"data", fs::absolute(opts_.data).string()},
             {"data_hash", setup_.data_hash},
             {"data_landmark_source", d_.landmark_source},
             {"character", d_.character},
             {"character_file", character_.empty() ? json() : json(fs::absolute(character_).lexically_normal().string())},
             {"config_key", key_},
             {"config_yaml", cfg_.source_text},
             {"seed", cfg_.seed},
             {"epochs_done", report_.log.size()},
             {"best_epoch", report_.best_epoch},
             {"best_val_loss", std::isfinite(best_val_) ? best_val_ : -1.0},
             {"train_seconds", report_.train_seconds},
             {"log", log_json(report_.log)}};
    // Recorded only when a step has several parts, so other runs keep their
    // bytes.
    if (parts_ > 1) meta_["parts"] = parts_;
    if (!checkpoints_.empty()) meta_["checkpoints"] = checkpoints_;
    write_json(files_.model(), meta_);
  }

  // One epoch of steps; appends its EpochLog (without the validation
  // figures) and returns the seconds a step spent in the ranks' sum.
  double run_epoch(int epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    const size_t n_train = split_.train.size();
    // Shuffle and noise depend only on (seed, epoch, and the step's part):
    // a resumed run, and every rank, draws the same.
    std::vector<size_t> order = split_.train;
    Rng(cfg_.seed, kShuffleStream + static_cast<uint64_t>(epoch)).shuffle(order);
    if (parts_ == 1) {
      Rng noise(cfg_.seed, kNoiseStream + static_cast<uint64_t>(epoch));
      setup_.inputs->training(order, noise, x_.data());
    }
    for (size_t s = 0; s < n_train; ++s) std::copy_n(&d_.weights[order[s] * k_], k_, &y_[s * k_]);
    const double lr = learning_rate(cfg_, epoch);
    adam_->set_lr(lr);
    net_->train();
    // A step takes batch x parts samples; rank r its r-th part of them.
    const size_t bsz = static_cast<size_t>(cfg_.batch) * static_cast<size_t>(parts_);
    const size_t batches = (n_train + bsz - 1) / bsz;
    std::unique_ptr<Progress> bar;
    if (!opts_.quiet && writer_) {
      bar = std::make_unique<Progress>(opts_.log_prefix + variant_ + " epoch " + std::to_string(epoch + 1) + "/" +
                                           std::to_string(cfg_.epochs), batches);
    }
    double sum = 0, sum_all = 0, sum_active = 0, sync_seconds = 0;
    for (size_t b = 0; b < batches; ++b) {
      const size_t lo = b * bsz, n = std::min(bsz, n_train - lo);
      const std::array<float, 3> losses =
          parts_ == 1 ? step(lo, n) : step_in_parts(order, epoch, b, batches, lo, n, sync_seconds);
      sum += static_cast<double>(losses[0]);
      sum_all += static_cast<double>(losses[1]);
      sum_active += static_cast<double>(losses[2]);
      adam_->step();
      if (bar) bar->advance();
    }
    if (bar) bar->finish();
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EpochLog e;
    e.epoch = epoch + 1;
    e.loss = sum / static_cast<double>(batches);
    e.loss_all = sum_all / static_cast<double>(batches);
    e.loss_active = sum_active / static_cast<double>(batches);
    e.lr = lr;
    e.seconds = seconds;
    e.samples_per_s = static_cast<double>(n_train) / seconds;
    report_.log.push_back(e);
    report_.train_seconds += seconds;
    return sync_seconds / static_cast<double>(batches);
  }

  // The gradient of samples [lo, lo + n) of the epoch's order (one part).
  std::array<float, 3> step(size_t lo, size_t n) {
    const torch::Tensor xb = view(x_, lo * kLandmarkFloats, {static_cast<int64_t>(n), 68, 2});
    const torch::Tensor yb = view(y_, lo * k_, {static_cast<int64_t>(n), static_cast<int64_t>(k_)});
    auto [loss, all, active] = loss_terms(net_->forward(xb), yb, cfg_.loss_all, cfg_.loss_active);
    loss.backward();
    return {loss.item<float>(), all.item<float>(), active.item<float>()};
  }

  // The same step as parts (this rank's, or all of them in order on one
  // process), each part's loss normalised by the whole step's counts so the
  // parts' gradients add up to the step's; with ranks, summed across them.
  std::array<float, 3> step_in_parts(const std::vector<size_t>& order, int epoch, size_t b, size_t batches, size_t lo,
                                     size_t n, double& sync_seconds) {
    std::array<float, 3> losses{0, 0, 0};
    const auto active_count =
        static_cast<double>(std::count_if(&y_[lo * k_], &y_[(lo + n) * k_], [](float v) { return v > 0; }));
    const int first = group_ ? rank_ : 0, last = group_ ? rank_ + 1 : parts_;
    for (int part = first; part < last; ++part) {
      const size_t a = lo + n * static_cast<size_t>(part) / static_cast<size_t>(parts_);
      const size_t e = lo + n * static_cast<size_t>(part + 1) / static_cast<size_t>(parts_);
      if (e == a) continue;
      const std::vector<size_t> samples(order.begin() + static_cast<std::ptrdiff_t>(a),
                                        order.begin() + static_cast<std::ptrdiff_t>(e));
      Rng noise(cfg_.seed, kPartNoiseStream + (static_cast<uint64_t>(epoch) * batches + b) * static_cast<uint64_t>(parts_) +
                               static_cast<uint64_t>(part));
      setup_.inputs->training(samples, noise, &x_[a * kLandmarkFloats]);
      const torch::Tensor xb = view(x_, a * kLandmarkFloats, {static_cast<int64_t>(e - a), 68, 2});
      const torch::Tensor yb = view(y_, a * k_, {static_cast<int64_t>(e - a), static_cast<int64_t>(k_)});
      auto [loss, all, active] = loss_terms_part(net_->forward(xb), yb, cfg_.loss_all, cfg_.loss_active,
                                                 static_cast<double>(n * k_), active_count);
      loss.backward();  // adds to the parts before it
      losses[0] += loss.item<float>();
      losses[1] += all.item<float>();
      losses[2] += active.item<float>();
    }
    if (group_) {
      const auto s0 = std::chrono::steady_clock::now();
      sum_over_ranks(*group_, params_, losses, flat_);
      sync_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - s0).count();
    }
    return losses;
  }

  // Rank 0: the validation figures into e, and the epoch's log line.
  void validation(EpochLog& e, double sync_per_step) {
    {
      const std::vector<float> pv = run_net(net_, val_x_.data(), split_.val.size(), k_);
      torch::NoGradGuard no_grad;
      const auto n = static_cast<int64_t>(split_.val.size());
      auto [vl, va, vact] = loss_terms(view(pv, 0, {n, static_cast<int64_t>(k_)}),
                                       view(val_truth_, 0, {n, static_cast<int64_t>(k_)}), cfg_.loss_all, cfg_.loss_active);
      e.val_loss = vl.item<double>();
      e.val_mse = va.item<double>();
    }
    // With ranks: the time a step spends in the sum (waiting for the
    // slowest rank, then the transfer).
    const std::string sync = group_ ? fmt::format(", sync {:.2f} ms/step", 1e3 * sync_per_step) : "";
    spdlog::info("{}{} epoch {}/{}: loss {:.5f} (all {:.5f}, active {:.5f}), val loss {:.5f}, val mse {:.5f}, lr {:.3g}, "
                 "{:.0f} samples/s{}",
                 opts_.log_prefix, variant_, e.epoch, cfg_.epochs, e.loss, e.loss_all, e.loss_active, e.val_loss,
                 e.val_mse, e.lr, e.samples_per_s, sync);
  }

  // Rank 0, after each epoch. The checkpoints are staged under names of
  // their epoch, the log and curves written, then model.json (the epochs
  // done) commits the epoch and the checkpoints are renamed into place,
  // which needs no space. A kill or a full disk anywhere leaves what --resume
  // continues as if nothing had happened (open_run settles the stages).
  void checkpoint(const EpochLog& e) {
    const size_t done = report_.log.size();
    const bool best = e.val_loss < best_val_;
    if (best) {
      best_val_ = e.val_loss;
      report_.best_epoch = e.epoch;
      torch::serialize::OutputArchive a;
      net_->save(a);
      const std::string bytes = archive_bytes(a);
      checkpoints_[files_.best().filename().string()] = checkpoint_hash(bytes);
      write_file_atomic(files_.staged(files_.best(), done), bytes);
    }
    const std::string state = state_bytes(net_, *adam_);
    checkpoints_[files_.last().filename().string()] = checkpoint_hash(state);
    write_file_atomic(files_.staged(files_.last(), done), state);
    write_file_atomic(files_.log(), log_csv(report_.log));
    write_curves(files_.curves(), report_.log, opts_.out.filename().string() + " (" + variant_ + ")", loss_label(cfg_));
    write_meta();
    commit_temp(files_.staged(files_.last(), done), files_.last());
    if (best) commit_temp(files_.staged(files_.best(), done), files_.best());
  }

  // Rank 0, at the end: test-split figures of the best model, on the run's
  // own kind of input (metrics.json, per_target.csv).
  void write_test_metrics() {
    {
      torch::serialize::InputArchive a;
      load_archive(a, files_.best(), checkpoints_);
      load_net(net_, a, files_.best(), variant_);
    }
    const std::vector<float> test_x = setup_.inputs->evaluation(split_.test, kTestStream);
    const std::vector<float> pred = run_net(net_, test_x.data(), split_.test.size(), k_);
    report_.test = weight_errors(d_, split_.test, pred);
    if (!character_.empty()) {
      const Character c = load_character(character_);
      add_reprojection(report_.test, d_, split_.test, pred, c, setup_.regions.point_lists());
    }
    write_json(files_.metrics(), evaluation_json(report_.test, d_.blendshape_names, setup_.regions.region_names()));
    std::string pt = "target,region_or_group,test_mse,test_r2\n";
    for (size_t t = 0; t < k_; ++t) {
      char buf[96];
      std::snprintf(buf, sizeof buf, ",%.6g,%.4f\n", report_.test.per_target[t], report_.test.per_target_r2[t]);
      pt += d_.blendshape_names[t] + "," + setup_.regions.source_name(setup_.regions.target_source[t]) + buf;
    }
    write_file_atomic(files_.per_target(), pt);
  }

  const TrainConfig& cfg_;
  const TrainOptions& opts_;
  std::unique_ptr<ProcessGroup> group_;
  const int rank_, ranks_;
  const bool writer_;  // rank 0: the only one that touches the run directory
  const RunFiles files_;
  const RunSetup setup_;
  const Dataset& d_;
  const Split& split_;
  const size_t k_;
  const std::string variant_;
  const fs::path character_;
  const int parts_;
  const std::string key_;

  json meta_;
  CheckpointHashes checkpoints_;  // model.json's record of last.pt and best.pt
  LandmarkNet net_{nullptr};
  std::unique_ptr<FusedAdam> adam_;
  std::vector<float> in_mean_, in_std_;
  TrainReport report_;
  double best_val_ = std::numeric_limits<double>::infinity();

  std::vector<float> x_, y_, val_x_, val_truth_;  // the epoch's inputs and truth; validation's
  std::vector<torch::Tensor> params_;
  std::vector<float> flat_;  // the ranks' sum: every gradient, then the 3 losses
};

}  // namespace

TrainReport train(const TrainConfig& cfg, const TrainOptions& opts) { return Training(cfg, opts).run(); }

}  // namespace fxr::train
