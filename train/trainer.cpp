#include "train/trainer.hpp"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <functional>
#include <cmath>
#include <nlohmann/json.hpp>
#include <numeric>
#include <span>
#include <sstream>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/hash.hpp"
#include "core/resources.hpp"
#include "core/image.hpp"
#include "core/progress.hpp"
#include "core/random.hpp"
#include "train/conventions.hpp"
#include "train/distributed.hpp"
#include "train/inputs.hpp"
#include "train/network.hpp"

namespace fxr::train {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

constexpr uint64_t kSplitStream = 0x5b17, kShuffleStream = 1ULL << 40, kNoiseStream = 1ULL << 41;
// A step of several parts draws each part's noise from its own stream, so a
// rank prepares its part alone (and one process accumulating draws the same).
constexpr uint64_t kPartNoiseStream = 1ULL << 44;
// 2: input statistics and the output function (format 1 runs scaled inputs
// by a constant and had no such buffers).
constexpr int kRunFormat = 2;

json sizes_json(const NetworkSizes& s) {
  return {{"conv1", s.conv1}, {"conv2", s.conv2}, {"kernel", s.kernel}, {"hidden", s.hidden},
          {"head_hidden", s.head_hidden}, {"mlp_hidden", s.mlp_hidden}, {"context", s.context},
          {"symmetric", s.symmetric}};
}

NetworkSizes sizes_from(const json& j) {
  NetworkSizes s;
  s.conv1 = j.at("conv1");
  s.conv2 = j.at("conv2");
  s.kernel = j.at("kernel");
  s.hidden = j.at("hidden");
  s.head_hidden = j.at("head_hidden");
  s.mlp_hidden = j.at("mlp_hidden");
  s.context = j.at("context");
  s.symmetric = j.at("symmetric");
  return s;
}

json evaluation_json(const Evaluation& e, const std::vector<std::string>& names,
                     const std::vector<std::string>& region_names) {
  json per_target = json::object(), per_region = json::object(), r2 = json::object();
  for (size_t t = 0; t < e.per_target.size(); ++t) per_target[names[t]] = e.per_target[t];
  for (size_t t = 0; t < e.per_target_r2.size(); ++t) {
    r2[names[t]] = std::isfinite(e.per_target_r2[t]) ? json(e.per_target_r2[t]) : json();
  }
  for (size_t r = 0; r < e.reprojection_per_region.size(); ++r) per_region[region_names[r]] = e.reprojection_per_region[r];
  return {{"samples", e.samples}, {"mse_all", e.mse_all}, {"mse_active", e.mse_active},
          {"reprojection_px2", e.reprojection}, {"reprojection_per_region_px2", per_region},
          {"per_target_mse", per_target}, {"per_target_r2", r2}, {"median_r2", e.median_r2},
          {"learned_targets", e.learned}, {"learned_threshold_r2", kLearnedR2}};
}

json log_json(const std::vector<EpochLog>& log) {
  json a = json::array();
  for (const auto& e : log) {
    a.push_back({{"epoch", e.epoch}, {"loss", e.loss}, {"loss_all", e.loss_all}, {"loss_active", e.loss_active},
                 {"val_loss", e.val_loss}, {"val_mse", e.val_mse}, {"lr", e.lr}, {"samples_per_s", e.samples_per_s},
                 {"seconds", e.seconds}});
  }
  return a;
}

std::vector<EpochLog> log_from(const json& a) {
  std::vector<EpochLog> log;
  for (const auto& j : a) {
    EpochLog e;
    e.epoch = j.at("epoch");
    e.loss = j.at("loss");
    e.loss_all = j.at("loss_all");
    e.loss_active = j.at("loss_active");
    e.val_loss = j.at("val_loss");
    e.val_mse = j.at("val_mse");
    e.lr = j.at("lr");
    e.samples_per_s = j.at("samples_per_s");
    e.seconds = j.at("seconds");
    log.push_back(e);
  }
  return log;
}

std::string log_csv(const std::vector<EpochLog>& log) {
  std::string s = "epoch,loss,loss_all,loss_active,val_loss,val_mse,lr,samples_per_s,seconds\n";
  char buf[256];
  for (const auto& e : log) {
    std::snprintf(buf, sizeof buf, "%d,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.1f,%.2f\n", e.epoch, e.loss, e.loss_all,
                  e.loss_active, e.val_loss, e.val_mse, e.lr, e.samples_per_s, e.seconds);
    s += buf;
  }
  return s;
}

json read_json(const fs::path& file) {
  try {
    return json::parse(read_file(file));
  } catch (const json::exception& e) {
    throw Error(file.string() + ": not valid JSON (" + e.what() + ")");
  }
}

void write_json(const fs::path& file, const json& j) { write_file_atomic(file, j.dump(1) + "\n"); }

std::string archive_bytes(torch::serialize::OutputArchive& a) {
  std::ostringstream s;
  a.save_to(s);
  return s.str();
}

// `bytes` read from `file` (named in the error).
void load_archive_bytes(torch::serialize::InputArchive& a, const std::string& bytes, const fs::path& file) {
  std::istringstream s(bytes);
  try {
    a.load_from(s);
  } catch (const c10::Error&) {
    throw Error(file.string() + ": not a torch checkpoint (corrupt?)");
  }
}

void load_archive(torch::serialize::InputArchive& a, const fs::path& file) { load_archive_bytes(a, read_file(file), file); }

// Loads parameters into `net`, naming the file when they do not fit.
void load_net(LandmarkNet& net, torch::serialize::InputArchive& a, const fs::path& file, const std::string& variant) {
  try {
    net->load(a);
  } catch (const c10::Error&) {
    throw Error(file.string() + ": its parameters do not fit a '" + variant +
                "' network with these regions and sizes (a checkpoint of another variant?)");
  }
}

void check_finite(std::span<const float> v, const std::string& what, size_t per_sample) {
  for (size_t i = 0; i < v.size(); ++i) {
    if (!std::isfinite(v[i])) {
      throw Error(what + ": sample " + std::to_string(i / per_sample) + " has a non-finite value (NaN or inf)");
    }
  }
}

struct RunFiles {
  fs::path dir;
  fs::path model() const { return dir / "model.json"; }
  fs::path split() const { return dir / "split.json"; }
  fs::path last() const { return dir / "last.pt"; }
  fs::path best() const { return dir / "best.pt"; }
  fs::path log() const { return dir / "log.csv"; }
  fs::path curves() const { return dir / "curves.png"; }
  fs::path metrics() const { return dir / "metrics.json"; }
  fs::path per_target() const { return dir / "per_target.csv"; }
  fs::path conventions() const { return dir / "conventions.json"; }
};

json template_json(const face::AlignmentTemplate& t) {
  json pts = json::array();
  for (const auto& p : t.points) pts.push_back({p.x(), p.y()});
  return {{"size", t.size}, {"points", pts}, {"fit_indices", t.fit_indices}};
}

face::AlignmentTemplate template_from(const json& j) {
  face::AlignmentTemplate t;
  t.size = j.at("size");
  for (size_t i = 0; i < t.points.size(); ++i) {
    t.points[i] = face::Vec2(j.at("points").at(i).at(0).get<float>(), j.at("points").at(i).at(1).get<float>());
  }
  t.fit_indices = j.at("fit_indices").get<std::vector<int>>();
  return t;
}

torch::Tensor view(const std::vector<float>& v, size_t offset, std::vector<int64_t> shape) {
  return torch::from_blob(const_cast<float*>(v.data() + offset), shape, torch::kFloat);
}

// Predictions of `net` for n contiguous landmark sets (n x 136 floats), in
// batches, read in place.
std::vector<float> run_net(LandmarkNet& net, const float* landmarks, size_t n, size_t k) {
  torch::NoGradGuard no_grad;
  net->eval();
  std::vector<float> out(n * k);
  constexpr size_t kBatch = 1024;
  for (size_t b = 0; b < n; b += kBatch) {
    const auto m = static_cast<int64_t>(std::min(kBatch, n - b));
    const torch::Tensor x = torch::from_blob(const_cast<float*>(landmarks + b * kLandmarkFloats), {m, 68, 2}, torch::kFloat);
    const torch::Tensor p = net->forward(x).contiguous();
    std::copy_n(p.data_ptr<float>(), static_cast<size_t>(m) * k, &out[b * k]);
  }
  return out;
}

void write_curves(const fs::path& file, const std::vector<EpochLog>& log, const std::string& title,
                  const std::string& loss) {
  Curve train{"train loss", {}, {}, {31, 119, 180}, false}, val{"val loss", {}, {}, {214, 39, 40}, true};
  for (const auto& e : log) {
    train.x.push_back(e.epoch);
    train.y.push_back(std::max(e.loss, 1e-12));
    val.x.push_back(e.epoch);
    val.y.push_back(std::max(e.val_loss, 1e-12));
  }
  write_png(line_chart({train, val}, title, "epoch", loss, true), file);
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
  if (cfg.landmarks == LandmarkSource::Mapped) {
    r.conventions = std::make_unique<Conventions>(Conventions::load(cfg.conventions));
    r.conventions->check_dataset(d, opts.data.string());
    r.key += "|conventions=" + r.conventions->fingerprint();
  }
  r.key = hex(fnv1a(r.key));
  r.inputs = std::make_unique<RunInputs>(d, cfg, r.tmpl, r.conventions.get());
  r.split = make_split(d, cfg);
  return r;
}

}  // namespace

// The character for the reprojection metric and the run's record: the one
// given, else the dataset's own (by name and hash) beside the dataset or in
// data/characters; none found: the metric is skipped, with a warning.
fs::path run_character(const TrainOptions& opts, const Dataset& d) {
  if (!opts.character.empty()) {
    if (character_record(opts.character) != d.character) {
      spdlog::warn("{}: not the character {} was made with ({})", opts.character.string(), opts.data.string(),
                   d.character);
    }
    return opts.character;
  }
  const fs::path dir = opts.data.parent_path();
  if (auto found = locate_character(d.character, {dir / "characters", dir, "data/characters"})) return *found;
  spdlog::warn("{}: its character {} is not beside it nor in data/characters; no reprojection metric, and the run "
               "records no character file (pass --character)",
               opts.data.string(), d.character);
  return {};
}

namespace {

// Model and optimizer state, as last.pt holds it.
std::string state_bytes(LandmarkNet& net, const FusedAdam& adam) {
  torch::serialize::OutputArchive a, am, ao;
  net->save(am);
  adam.save(ao);
  a.write("model", am);
  a.write("optimizer", ao);
  return archive_bytes(a);
}

void load_state(const std::string& bytes, const fs::path& file, const std::string& variant, LandmarkNet& net,
                FusedAdam& adam) {
  torch::serialize::InputArchive a, am, ao;
  load_archive_bytes(a, bytes, file);
  a.read("model", am);
  a.read("optimizer", ao);
  load_net(net, am, file, variant);
  adam.load(ao);
}

// What rank 0 found in the run directory, for the others.
struct RunStart {
  json meta;                // model.json of the run resumed; null when new
  std::string state;        // last.pt's bytes when resumed
};

// Rank 0's check of the run directory: one run per directory, resumed only
// with the same variant, data, config and parts per step.
RunStart open_run(const RunFiles& files, const TrainOptions& opts, const std::string& variant,
                  const std::string& data_hash, const std::string& key, int parts) {
  RunStart s;
  if (!fs::exists(files.model())) {
    fs::create_directories(opts.out);
    check_writable(files.model());
    return s;
  }
  if (!opts.resume) {
    throw Error(opts.out.string() + " already holds a run (--resume continues it; or choose another --out)");
  }
  s.meta = read_json(files.model());
  const json& meta = s.meta;
  if (meta.value("format", 0) != kRunFormat) {
    throw Error(opts.out.string() + " holds a run of an older fxr (run format " + std::to_string(meta.value("format", 0)) +
                "); train into a new directory");
  }
  if (meta.value("variant", "") != variant) {
    throw Error(opts.out.string() + " holds a '" + meta.value("variant", "?") + "' run, not '" + variant + "'");
  }
  if (meta.value("data_hash", "") != data_hash) throw Error(opts.out.string() + " was trained on another dataset");
  if (const int was = meta.value("parts", 1); was != parts) {
    throw Error(opts.out.string() + " was trained with steps of " + std::to_string(was) +
                " part(s) (ranks x accumulate); resume it with " + std::to_string(was) + ", not " +
                std::to_string(parts));
  }
  if (meta.value("config_key", "") != key) throw Error(opts.out.string() + " was trained with another config");
  if (fs::exists(files.last())) s.state = read_file(files.last());
  return s;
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

}  // namespace

TrainReport train(const TrainConfig& cfg, const TrainOptions& opts) {
  validate(cfg);
  if (opts.distributed && cfg.accumulate > 1) {
    throw Error("train: accumulate: " + std::to_string(cfg.accumulate) +
                " with --distributed: each rank's slice is one part of a step (the global batch is batch x ranks); set "
                "accumulate: 1");
  }
  std::unique_ptr<ProcessGroup> group;
  if (opts.distributed) {
    const Rendezvous r = rendezvous_from(process_env());
    if (r.rank == 0) spdlog::info("train: {} ranks meet at {}:{} (from {})", r.world, r.addr, r.port, r.source);
    group = std::make_unique<ProcessGroup>(r, std::chrono::seconds(opts.timeout_s));
  }
  const int rank = group ? group->rank() : 0, ranks = group ? group->world() : 1;
  const bool writer = rank == 0;
  const RunFiles files{opts.out};
  const RunSetup setup = set_up(cfg, opts);
  const Dataset& d = setup.data;
  const Split& split = setup.split;
  const size_t k = d.targets;
  const std::string variant = variant_name(cfg.variant);
  const fs::path character = writer ? run_character(opts, d) : fs::path();
  // A step is `parts` slices of `batch` samples, summed in order: one per
  // rank, or accumulated on one process. Another count is another run; the
  // same count is the same run either way (a run may resume on the other).
  const int parts = ranks * cfg.accumulate;
  const std::string key = parts > 1 ? hex(fnv1a(setup.key + "|parts=" + std::to_string(parts))) : setup.key;

  auto open = [&] { return open_run(files, opts, variant, setup.data_hash, key, parts); };
  RunStart start = group ? share_start(*group, open) : open();
  json meta = start.meta;
  const bool exists = !meta.is_null();

  torch::set_num_threads(cfg.threads);
  LandmarkNet net(cfg.variant, setup.regions, cfg.sizes, cfg.output, static_cast<int>(d.align_size));
  net->initialise(cfg.seed);
  // The input statistics and the starting output are the training split's.
  std::vector<float> in_mean(kLandmarkFloats, 0.5f * static_cast<float>(d.align_size)), in_std(kLandmarkFloats, in_mean[0]);
  if (cfg.input == InputNorm::Standardise) setup.inputs->statistics(split.train, in_mean, in_std);
  net->set_input_statistics(in_mean, in_std);
  if (cfg.output_bias_mean) {
    // Accumulated in float, not with mean_weights(): the last bit of the
    // starting bias changes every trained run's bytes and figures.
    std::vector<float> weight_mean(k, 0.f);
    for (size_t i : split.train)
      for (size_t t = 0; t < k; ++t) weight_mean[t] += d.weights[i * k + t] / static_cast<float>(split.train.size());
    net->set_output_bias(weight_mean);
  }

  FusedAdam adam(net->parameters(), {cfg.lr, cfg.beta1, cfg.beta2, cfg.eps, cfg.weight_decay, cfg.decoupled_weight_decay});
  TrainReport report;
  report.rank = rank;
  report.ranks = ranks;
  report.parameters = net->parameter_count();
  double best_val = std::numeric_limits<double>::infinity();
  if (exists) {
    report.log = log_from(meta.at("log"));
    report.best_epoch = meta.at("best_epoch");
    best_val = meta.at("best_val_loss");
    report.train_seconds = meta.at("train_seconds");
  }
  // Every rank starts from rank 0's state, resumed or new.
  if (group) {
    std::string state = writer ? state_bytes(net, adam) : "";
    if (writer && !start.state.empty()) state = start.state;
    group->broadcast(state);
    if (!writer) load_state(state, files.last(), variant, net, adam);
  }
  if (writer && !start.state.empty()) load_state(start.state, files.last(), variant, net, adam);
  start.state.clear();

  auto write_meta = [&] {
    meta = {{"format", kRunFormat},
            {"fxr_version", FXR_VERSION},
            {"variant", variant},
            {"output", output_name(cfg.output)},
            {"blendshape_names", d.blendshape_names},
            {"regions_yaml", setup.regions_text},
            {"network", sizes_json(cfg.sizes)},
            {"parameters", report.parameters},
            {"alignment", template_json(setup.tmpl)},
            {"input", {{"normalisation", input_norm_name(cfg.input)}, {"mean", in_mean}, {"std", in_std}}},
            {"landmarks", landmark_source_name(cfg.landmarks)},
            {"conventions", setup.conventions ? json(files.conventions().filename().string()) : json()},
            {"data", fs::absolute(opts.data).string()},
            {"data_hash", setup.data_hash},
            {"data_landmark_source", d.landmark_source},
            {"character", d.character},
            {"character_file", character.empty() ? json() : json(fs::absolute(character).lexically_normal().string())},
            {"config_key", key},
            {"config_yaml", cfg.source_text},
            {"seed", cfg.seed},
            {"epochs_done", report.log.size()},
            {"best_epoch", report.best_epoch},
            {"best_val_loss", std::isfinite(best_val) ? best_val : -1.0},
            {"train_seconds", report.train_seconds},
            {"log", log_json(report.log)}};
    // Recorded only when a step has several parts, so other runs keep their
    // bytes.
    if (parts > 1) meta["parts"] = parts;
    write_json(files.model(), meta);
  };
  if (writer && !exists) {
    write_json(files.split(), {{"train", split.train}, {"val", split.val}, {"test", split.test}});
    if (setup.conventions) setup.conventions->save(files.conventions());
    write_meta();
  }

  const size_t n_train = split.train.size();
  std::vector<float> x(n_train * kLandmarkFloats), y(n_train * k);
  const std::vector<float> val_x = writer ? setup.inputs->evaluation(split.val, kValStream) : std::vector<float>();
  const std::vector<float> val_truth = writer ? rows_of(d.weights, split.val, k) : std::vector<float>();
  // A step takes batch x parts samples; rank r its r-th part of them.
  const size_t bsz = static_cast<size_t>(cfg.batch) * static_cast<size_t>(parts);
  const std::vector<torch::Tensor> params = net->parameters();
  std::vector<float> flat;
  if (group) {
    size_t n = 3;
    for (const auto& p : params) n += static_cast<size_t>(p.numel());
    flat.resize(n);
  }

  for (int epoch = static_cast<int>(report.log.size()); epoch < cfg.epochs; ++epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    // Shuffle and noise depend only on (seed, epoch, and the step's part):
    // a resumed run, and every rank, draws the same.
    std::vector<size_t> order = split.train;
    Rng(cfg.seed, kShuffleStream + static_cast<uint64_t>(epoch)).shuffle(order);
    if (parts == 1) {
      Rng noise(cfg.seed, kNoiseStream + static_cast<uint64_t>(epoch));
      setup.inputs->training(order, noise, x.data());
    }
    for (size_t s = 0; s < n_train; ++s) std::copy_n(&d.weights[order[s] * k], k, &y[s * k]);
    const double lr = learning_rate(cfg, epoch);
    adam.set_lr(lr);
    net->train();
    const size_t batches = (n_train + bsz - 1) / bsz;
    std::unique_ptr<Progress> bar;
    if (!opts.quiet && writer) {
      bar = std::make_unique<Progress>(opts.log_prefix + variant + " epoch " + std::to_string(epoch + 1) + "/" +
                                           std::to_string(cfg.epochs), batches);
    }
    double sum = 0, sum_all = 0, sum_active = 0, sync_seconds = 0;
    for (size_t b = 0; b < batches; ++b) {
      const size_t lo = b * bsz, n = std::min(bsz, n_train - lo);
      std::array<float, 3> losses{0, 0, 0};
      if (parts == 1) {
        const torch::Tensor xb = view(x, lo * kLandmarkFloats, {static_cast<int64_t>(n), 68, 2});
        const torch::Tensor yb = view(y, lo * k, {static_cast<int64_t>(n), static_cast<int64_t>(k)});
        auto [loss, all, active] = loss_terms(net->forward(xb), yb, cfg.loss_all, cfg.loss_active);
        loss.backward();
        losses = {loss.item<float>(), all.item<float>(), active.item<float>()};
      } else {
        // Each part's loss is normalised by the whole step's counts, so the
        // parts' gradients add up to the step's.
        const auto active_count = static_cast<double>(std::count_if(&y[lo * k], &y[(lo + n) * k], [](float v) { return v > 0; }));
        const int first = group ? rank : 0, last = group ? rank + 1 : parts;
        for (int part = first; part < last; ++part) {
          const size_t a = lo + n * static_cast<size_t>(part) / static_cast<size_t>(parts);
          const size_t e = lo + n * static_cast<size_t>(part + 1) / static_cast<size_t>(parts);
          if (e == a) continue;
          const std::vector<size_t> samples(order.begin() + static_cast<std::ptrdiff_t>(a),
                                            order.begin() + static_cast<std::ptrdiff_t>(e));
          Rng noise(cfg.seed, kPartNoiseStream + (static_cast<uint64_t>(epoch) * batches + b) * static_cast<uint64_t>(parts) +
                                  static_cast<uint64_t>(part));
          setup.inputs->training(samples, noise, &x[a * kLandmarkFloats]);
          const torch::Tensor xb = view(x, a * kLandmarkFloats, {static_cast<int64_t>(e - a), 68, 2});
          const torch::Tensor yb = view(y, a * k, {static_cast<int64_t>(e - a), static_cast<int64_t>(k)});
          auto [loss, all, active] = loss_terms_part(net->forward(xb), yb, cfg.loss_all, cfg.loss_active,
                                                     static_cast<double>(n * k), active_count);
          loss.backward();  // adds to the parts before it
          losses[0] += loss.item<float>();
          losses[1] += all.item<float>();
          losses[2] += active.item<float>();
        }
        if (group) {
          const auto s0 = std::chrono::steady_clock::now();
          sum_over_ranks(*group, params, losses, flat);
          sync_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - s0).count();
        }
      }
      sum += static_cast<double>(losses[0]);
      sum_all += static_cast<double>(losses[1]);
      sum_active += static_cast<double>(losses[2]);
      adam.step();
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
    report.log.push_back(e);
    report.train_seconds += seconds;
    if (!writer) continue;
    {
      const std::vector<float> pv = run_net(net, val_x.data(), split.val.size(), k);
      torch::NoGradGuard no_grad;
      const auto n = static_cast<int64_t>(split.val.size());
      auto [vl, va, vact] = loss_terms(view(pv, 0, {n, static_cast<int64_t>(k)}), view(val_truth, 0, {n, static_cast<int64_t>(k)}),
                                       cfg.loss_all, cfg.loss_active);
      report.log.back().val_loss = e.val_loss = vl.item<double>();
      report.log.back().val_mse = e.val_mse = va.item<double>();
    }
    // With ranks: the time a step spends in the sum (waiting for the
    // slowest rank, then the transfer).
    const std::string sync =
        group ? fmt::format(", sync {:.2f} ms/step", 1e3 * sync_seconds / static_cast<double>(batches)) : "";
    spdlog::info("{}{} epoch {}/{}: loss {:.5f} (all {:.5f}, active {:.5f}), val loss {:.5f}, val mse {:.5f}, lr {:.3g}, "
                 "{:.0f} samples/s{}",
                 opts.log_prefix, variant, e.epoch, cfg.epochs, e.loss, e.loss_all, e.loss_active, e.val_loss,
                 e.val_mse, lr, e.samples_per_s, sync);
    // Best first, then last, then the metadata that points at them: a kill in
    // between leaves the previous epoch's consistent state.
    if (e.val_loss < best_val) {
      best_val = e.val_loss;
      report.best_epoch = e.epoch;
      torch::serialize::OutputArchive a;
      net->save(a);
      write_file_atomic(files.best(), archive_bytes(a));
    }
    write_file_atomic(files.last(), state_bytes(net, adam));
    write_meta();
    write_file_atomic(files.log(), log_csv(report.log));
    write_curves(files.curves(), report.log, opts.out.filename().string() + " (" + variant + ")", loss_label(cfg));
  }
  if (!writer) return report;

  // Test-split figures of the best model, on the run's own kind of input.
  {
    torch::serialize::InputArchive a;
    load_archive(a, files.best());
    load_net(net, a, files.best(), variant);
  }
  const std::vector<float> test_x = setup.inputs->evaluation(split.test, kTestStream);
  const std::vector<float> pred = run_net(net, test_x.data(), split.test.size(), k);
  report.test = weight_errors(d, split.test, pred);
  if (!character.empty()) {
    const Character c = load_character(character);
    add_reprojection(report.test, d, split.test, pred, c, setup.regions.point_lists());
  }
  write_json(files.metrics(), evaluation_json(report.test, d.blendshape_names, setup.regions.region_names()));
  std::string pt = "target,region_or_group,test_mse,test_r2\n";
  for (size_t t = 0; t < k; ++t) {
    char buf[96];
    std::snprintf(buf, sizeof buf, ",%.6g,%.4f\n", report.test.per_target[t], report.test.per_target_r2[t]);
    pt += d.blendshape_names[t] + "," + setup.regions.source_name(setup.regions.target_source[t]) + buf;
  }
  write_file_atomic(files.per_target(), pt);
  return report;
}

void set_torch_threads(int threads) { torch::set_num_threads(threads); }

struct Model::Impl {
  Variant variant;
  Output output = Output::Sigmoid;
  NetworkSizes sizes;
  std::string data_hash, character;
  fs::path character_file;
  std::vector<std::string> names;
  face::AlignmentTemplate alignment;
  RegionMap regions;
  Split split;
  LandmarkNet net{nullptr};
};

Model::Model(const fs::path& run) : impl_(std::make_unique<Impl>()) {
  const RunFiles files{run};
  if (!fs::is_directory(run)) throw Error(run.string() + ": no such run directory (made by fxr train)");
  if (!fs::exists(files.model())) throw Error(run.string() + ": no model.json (not a run directory made by fxr train)");
  const json meta = read_json(files.model());
  if (meta.value("format", 0) != kRunFormat) {
    throw Error(run.string() + ": a run of an older fxr (run format " + std::to_string(meta.value("format", 0)) +
                ", this fxr reads " + std::to_string(kRunFormat) + "); train it again");
  }
  try {
    impl_->variant = parse_variant(meta.at("variant"));
    impl_->output = parse_output(meta.at("output"));
    impl_->names = meta.at("blendshape_names").get<std::vector<std::string>>();
    impl_->alignment = template_from(meta.at("alignment"));
    impl_->regions = parse_region_map(meta.at("regions_yaml"), run.string() + "/model.json regions", impl_->names);
    impl_->sizes = sizes_from(meta.at("network"));
    impl_->data_hash = meta.at("data_hash");
    impl_->character = meta.value("character", "");
    if (meta.contains("character_file") && meta["character_file"].is_string()) {
      impl_->character_file = meta["character_file"].get<std::string>();
    }
    impl_->net = LandmarkNet(impl_->variant, impl_->regions, impl_->sizes, impl_->output, impl_->alignment.size);
    if (fs::exists(files.split())) {
      const json s = read_json(files.split());
      impl_->split = {s.at("train"), s.at("val"), s.at("test")};
    }
  } catch (const json::exception& e) {
    throw Error(files.model().string() + ": " + e.what());
  }
  if (!fs::exists(files.best())) throw Error(run.string() + ": no best.pt yet (training has not finished an epoch)");
  torch::serialize::InputArchive a;
  load_archive(a, files.best());
  load_net(impl_->net, a, files.best(), variant_name(impl_->variant));
  impl_->net->eval();
}

Model::~Model() = default;
Model::Model(Model&&) noexcept = default;

std::vector<float> Model::predict(const float* aligned, size_t n) const {
  check_finite({aligned, n * kLandmarkFloats}, "predict: landmarks", kLandmarkFloats);
  return run_net(impl_->net, aligned, n, impl_->names.size());
}

const std::vector<std::string>& Model::blendshape_names() const { return impl_->names; }
const face::AlignmentTemplate& Model::alignment() const { return impl_->alignment; }
const Split& Model::split() const { return impl_->split; }
Variant Model::variant() const { return impl_->variant; }
Output Model::output() const { return impl_->output; }
const RegionMap& Model::regions() const { return impl_->regions; }
const NetworkSizes& Model::sizes() const { return impl_->sizes; }
const std::string& Model::data_hash() const { return impl_->data_hash; }
const std::string& Model::character_record() const { return impl_->character; }
const fs::path& Model::character_file() const { return impl_->character_file; }

std::vector<NamedArray> Model::arrays() const {
  std::vector<NamedArray> out;
  auto add = [&](const std::string& name, const torch::Tensor& t) {
    const torch::Tensor f = t.to(torch::kFloat).contiguous();
    NamedArray a{name, f.sizes().vec(), {}};
    a.values.assign(f.data_ptr<float>(), f.data_ptr<float>() + f.numel());
    out.push_back(std::move(a));
  };
  for (const auto& p : impl_->net->named_parameters()) add(p.key(), p.value());
  for (const auto& b : impl_->net->named_buffers()) add(b.key(), b.value());
  return out;
}

}  // namespace fxr::train
