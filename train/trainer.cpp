#include "train/trainer.hpp"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <span>
#include <sstream>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/hash.hpp"
#include "core/image.hpp"
#include "core/progress.hpp"
#include "core/random.hpp"
#include "core/yaml_util.hpp"
#include "train/network.hpp"

namespace fxr::train {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

constexpr uint64_t kSplitStream = 0x5b17, kShuffleStream = 1ULL << 40, kNoiseStream = 1ULL << 41;
constexpr int kRunFormat = 1;

// Everything that changes the result of a run; resume refuses a mismatch.
std::string config_key(const TrainConfig& c, const std::string& regions_text) {
  std::ostringstream s;
  s.precision(17);
  s << c.variant << '|' << c.batch << '|' << c.lr << '|' << c.lr_halve_every << '|' << c.beta1 << '|' << c.beta2
    << '|' << c.eps << '|' << c.weight_decay << '|' << c.loss_all << '|' << c.loss_active << '|' << c.noise_iod << '|'
    << c.landmarks << '|' << c.val_fraction << '|' << c.test_fraction << '|' << c.seed << '|' << c.sizes.conv1 << '|'
    << c.sizes.conv2 << '|' << c.sizes.kernel << '|' << c.sizes.hidden << '|' << c.sizes.head_hidden << '|'
    << c.sizes.mlp_hidden << '|' << regions_text;
  return hex(fnv1a(s.str()));
}

json sizes_json(const NetworkSizes& s) {
  return {{"conv1", s.conv1}, {"conv2", s.conv2}, {"kernel", s.kernel}, {"hidden", s.hidden},
          {"head_hidden", s.head_hidden}, {"mlp_hidden", s.mlp_hidden}};
}

NetworkSizes sizes_from(const json& j) {
  NetworkSizes s;
  s.conv1 = j.at("conv1");
  s.conv2 = j.at("conv2");
  s.kernel = j.at("kernel");
  s.hidden = j.at("hidden");
  s.head_hidden = j.at("head_hidden");
  s.mlp_hidden = j.at("mlp_hidden");
  return s;
}

json evaluation_json(const Evaluation& e, const std::vector<std::string>& names,
                     const std::vector<std::string>& region_names) {
  json per_target = json::object(), per_region = json::object();
  for (size_t t = 0; t < e.per_target.size(); ++t) per_target[names[t]] = e.per_target[t];
  for (size_t r = 0; r < e.reprojection_per_region.size(); ++r) per_region[region_names[r]] = e.reprojection_per_region[r];
  return {{"samples", e.samples}, {"mse_all", e.mse_all}, {"mse_active", e.mse_active},
          {"reprojection_px2", e.reprojection}, {"reprojection_per_region_px2", per_region},
          {"per_target_mse", per_target}};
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

void load_archive(torch::serialize::InputArchive& a, const fs::path& file) {
  const std::string bytes = read_file(file);
  std::istringstream s(bytes);
  try {
    a.load_from(s);
  } catch (const c10::Error&) {
    throw Error(file.string() + ": not a torch checkpoint (corrupt?)");
  }
}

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

// The dataset field a run trains on: /landmarks or /landmarks_projected.
const std::vector<float>& training_landmarks(const Dataset& d, const std::string& which) {
  return which == "projected" ? d.landmarks_projected : d.landmarks;
}

// Gaussian noise of sigma (fraction of the outer eye-corner distance) added to
// aligned landmarks, then aligned again. The same in distribution as noise
// added before alignment: alignment is a similarity fit, which commutes with
// similarity transforms, and isotropic noise scaled with the face stays
// isotropic. Works for every dataset (no need for the unaligned points).
void noisy_align(const float* in, float* out, double sigma_iod, Rng& rng, const face::AlignmentTemplate& t) {
  face::Points68 p = face::points_from(in);
  const double iod = static_cast<double>((p[45] - p[36]).norm());
  const double sigma = sigma_iod * iod;
  for (auto& q : p) {
    q.x() += static_cast<float>(rng.normal(0.0, sigma));
    q.y() += static_cast<float>(rng.normal(0.0, sigma));
  }
  face::write_points(face::align(p, t), out);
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

// Predictions of `net` for the samples (rows of `landmarks`), in batches.
// Predictions of `net` for n contiguous landmark sets (n x 136 floats), in
// batches, read in place.
std::vector<float> run_net(LandmarkNet& net, const float* landmarks, size_t n, size_t k) {
  torch::NoGradGuard no_grad;
  net->eval();
  std::vector<float> out(n * k);
  constexpr size_t kBatch = 1024;
  for (size_t b = 0; b < n; b += kBatch) {
    const auto m = static_cast<int64_t>(std::min(kBatch, n - b));
    const torch::Tensor x = torch::from_blob(const_cast<float*>(landmarks + b * 136), {m, 68, 2}, torch::kFloat);
    const torch::Tensor p = net->forward(x).contiguous();
    std::copy_n(p.data_ptr<float>(), static_cast<size_t>(m) * k, &out[b * k]);
  }
  return out;
}

// The same for the samples (rows of `landmarks`) of a split.
std::vector<float> run_net(LandmarkNet& net, const std::vector<float>& landmarks, const std::vector<size_t>& samples,
                           size_t k) {
  std::vector<float> rows(samples.size() * 136);
  for (size_t s = 0; s < samples.size(); ++s) std::copy_n(&landmarks[samples[s] * 136], 136, &rows[s * 136]);
  return run_net(net, rows.data(), samples.size(), k);
}

void write_curves(const fs::path& file, const std::vector<EpochLog>& log, const std::string& title) {
  Curve train{"train loss", {}, {}, {31, 119, 180}, false}, val{"val loss", {}, {}, {214, 39, 40}, true};
  for (const auto& e : log) {
    train.x.push_back(e.epoch);
    train.y.push_back(std::max(e.loss, 1e-12));
    val.x.push_back(e.epoch);
    val.y.push_back(std::max(e.val_loss, 1e-12));
  }
  write_png(line_chart({train, val}, title, "epoch", "loss (MSE + 0.1 active MSE)", true), file);
}

}  // namespace

TrainConfig default_train_config() { return TrainConfig{}; }

TrainConfig parse_train_config(const std::string& text, const std::string& name, const fs::path& base_dir) {
  TrainConfig c;
  YamlMap root = YamlMap::parse(text, name);
  root.get("variant", c.variant);
  root.get("epochs", c.epochs);
  root.get("batch", c.batch);
  root.get("lr", c.lr);
  root.get("lr_halve_every", c.lr_halve_every);
  if (root.has("adam")) {
    YamlMap a = root.map("adam");
    a.get("beta1", c.beta1);
    a.get("beta2", c.beta2);
    a.get("eps", c.eps);
    a.get("weight_decay", c.weight_decay);
    a.finish();
  }
  if (root.has("loss")) {
    YamlMap l = root.map("loss");
    l.get("all", c.loss_all);
    l.get("active", c.loss_active);
    l.finish();
  }
  root.get("noise_iod", c.noise_iod);
  root.get("landmarks", c.landmarks);
  if (root.has("split")) {
    YamlMap s = root.map("split");
    s.get("val", c.val_fraction);
    s.get("test", c.test_fraction);
    s.finish();
  }
  root.get("seed", c.seed);
  root.get("threads", c.threads);
  std::string regions;
  root.get("regions", regions);
  if (!regions.empty()) c.regions = base_dir / regions;
  if (root.has("network")) {
    YamlMap n = root.map("network");
    n.get("conv1", c.sizes.conv1);
    n.get("conv2", c.sizes.conv2);
    n.get("kernel", c.sizes.kernel);
    n.get("hidden", c.sizes.hidden);
    n.get("head_hidden", c.sizes.head_hidden);
    n.get("mlp_hidden", c.sizes.mlp_hidden);
    n.finish();
  }
  root.finish();
  c.source_text = text;
  validate(c);
  return c;
}

TrainConfig load_train_config(const fs::path& file) {
  return parse_train_config(read_file(file), file.filename().string(), file.parent_path());
}

void validate(const TrainConfig& c) {
  parse_variant(c.variant);
  auto need = [](bool ok, const std::string& what) {
    if (!ok) throw Error("train config: " + what);
  };
  need(c.epochs >= 1, "epochs must be >= 1");
  need(c.batch >= 1, "batch must be >= 1");
  need(c.lr > 0, "lr must be > 0");
  need(c.lr_halve_every >= 1, "lr_halve_every must be >= 1");
  need(c.beta1 >= 0 && c.beta1 < 1 && c.beta2 >= 0 && c.beta2 < 1, "adam betas must be in [0,1)");
  need(c.eps > 0 && c.weight_decay >= 0, "adam eps must be > 0 and weight_decay >= 0");
  need(c.loss_all >= 0 && c.loss_active >= 0 && c.loss_all + c.loss_active > 0, "loss weights must be >= 0, not both 0");
  need(c.noise_iod >= 0 && c.noise_iod < 1, "noise_iod must be in [0,1)");
  need(c.landmarks == "dataset" || c.landmarks == "projected", "landmarks must be dataset or projected");
  need(c.val_fraction > 0 && c.test_fraction > 0 && c.val_fraction + c.test_fraction < 1,
       "split fractions must be > 0 and leave training data");
  need(c.threads >= 1 && c.threads <= 256, "threads must be in [1,256]");
  const auto& s = c.sizes;
  need(s.conv1 >= 1 && s.conv2 >= 1 && s.hidden >= 1 && s.head_hidden >= 1 && s.mlp_hidden >= 1, "network sizes must be >= 1");
  need(s.kernel >= 1 && s.kernel % 2 == 1, "network.kernel must be odd");
}


Split make_split(const Dataset& d, const TrainConfig& cfg) {
  // Units are identity blocks, so no test face was seen in training; with one
  // identity for all (sigma 0) a block is still a run of consecutive samples.
  const auto it = d.settings.find("identity_every");
  const size_t every = it != d.settings.end() && it->second >= 1 ? static_cast<size_t>(it->second) : 50;
  const size_t units = (d.count + every - 1) / every;
  std::vector<size_t> order(units);
  std::iota(order.begin(), order.end(), 0);
  Rng rng(cfg.seed, kSplitStream);
  for (size_t i = units; i > 1; --i) std::swap(order[i - 1], order[static_cast<size_t>(rng.uniform() * static_cast<double>(i))]);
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

TrainReport train(const TrainConfig& cfg, const TrainOptions& opts) {
  validate(cfg);
  const Variant variant = parse_variant(cfg.variant);
  const RunFiles files{opts.out};
  const Dataset d = read_dataset(opts.data);
  const std::string regions_text = read_file(cfg.regions);
  const RegionMap regions = parse_region_map(regions_text, cfg.regions.filename().string(), d.blendshape_names);
  const std::vector<float>& lm = training_landmarks(d, cfg.landmarks);
  check_finite(lm, opts.data.string() + (cfg.landmarks == "projected" ? ": /landmarks_projected" : ": /landmarks"), 136);
  check_finite(d.weights, opts.data.string() + ": /weights", d.targets);
  const face::AlignmentTemplate tmpl = dataset_template(d);
  const std::string data_hash = hex(fnv1a(read_file(opts.data)));
  const std::string key = config_key(cfg, regions_text);
  const size_t k = d.targets;

  // A run directory holds one run: resume it or refuse to mix.
  json meta;
  const bool exists = fs::exists(files.model());
  if (exists && !opts.resume) {
    throw Error(opts.out.string() + " already holds a run (--resume continues it; or choose another --out)");
  }
  if (exists) {
    meta = read_json(files.model());
    if (meta.value("variant", "") != cfg.variant) {
      throw Error(opts.out.string() + " holds a '" + meta.value("variant", "?") + "' run, not '" + cfg.variant + "'");
    }
    if (meta.value("data_hash", "") != data_hash) throw Error(opts.out.string() + " was trained on another dataset");
    if (meta.value("config_key", "") != key) throw Error(opts.out.string() + " was trained with another config");
  } else {
    fs::create_directories(opts.out);
    check_writable(files.model());
  }

  torch::set_num_threads(cfg.threads);
  const Split split = make_split(d, cfg);
  LandmarkNet net(variant, regions, cfg.sizes, static_cast<int>(d.align_size));
  net->initialise(cfg.seed);
  FusedAdam adam(net->parameters(), {cfg.lr, cfg.beta1, cfg.beta2, cfg.eps, cfg.weight_decay});
  TrainReport report;
  report.parameters = net->parameter_count();
  double best_val = std::numeric_limits<double>::infinity();
  if (exists && fs::exists(files.last())) {
    torch::serialize::InputArchive a, am, ao;
    load_archive(a, files.last());
    a.read("model", am);
    a.read("optimizer", ao);
    load_net(net, am, files.last(), cfg.variant);
    adam.load(ao);
    report.log = log_from(meta.at("log"));
    report.best_epoch = meta.at("best_epoch");
    best_val = meta.at("best_val_loss");
    report.train_seconds = meta.at("train_seconds");
  }
  auto write_meta = [&] {
    meta = {{"format", kRunFormat},
            {"fxr_version", FXR_VERSION},
            {"variant", cfg.variant},
            {"blendshape_names", d.blendshape_names},
            {"regions_yaml", regions_text},
            {"network", sizes_json(cfg.sizes)},
            {"parameters", report.parameters},
            {"alignment", template_json(tmpl)},
            {"landmarks", cfg.landmarks},
            {"data", fs::absolute(opts.data).string()},
            {"data_hash", data_hash},
            {"data_landmark_source", d.landmark_source},
            {"character", d.character},
            {"config_key", key},
            {"config_yaml", cfg.source_text},
            {"seed", cfg.seed},
            {"epochs_done", report.log.size()},
            {"best_epoch", report.best_epoch},
            {"best_val_loss", std::isfinite(best_val) ? best_val : -1.0},
            {"train_seconds", report.train_seconds},
            {"log", log_json(report.log)}};
    write_json(files.model(), meta);
  };
  if (!exists) {
    write_json(files.split(), {{"train", split.train}, {"val", split.val}, {"test", split.test}});
    write_meta();
  }

  const size_t n_train = split.train.size();
  std::vector<float> x(n_train * 136), y(n_train * k);
  const std::vector<float> val_truth = [&] {
    std::vector<float> v(split.val.size() * k);
    for (size_t s = 0; s < split.val.size(); ++s) std::copy_n(&d.weights[split.val[s] * k], k, &v[s * k]);
    return v;
  }();
  const auto bsz = static_cast<size_t>(cfg.batch);

  for (int epoch = static_cast<int>(report.log.size()); epoch < cfg.epochs; ++epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    // Shuffle and noise depend only on (seed, epoch): a resumed run draws the same.
    std::vector<size_t> order = split.train;
    Rng shuffle(cfg.seed, kShuffleStream + static_cast<uint64_t>(epoch));
    for (size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[static_cast<size_t>(shuffle.uniform() * static_cast<double>(i))]);
    Rng noise(cfg.seed, kNoiseStream + static_cast<uint64_t>(epoch));
    for (size_t s = 0; s < n_train; ++s) {
      const size_t i = order[s];
      if (cfg.noise_iod > 0) {
        noisy_align(&lm[i * 136], &x[s * 136], cfg.noise_iod, noise, tmpl);
      } else {
        std::copy_n(&lm[i * 136], 136, &x[s * 136]);
      }
      std::copy_n(&d.weights[i * k], k, &y[s * k]);
    }
    const double lr = cfg.lr * std::pow(0.5, epoch / cfg.lr_halve_every);
    adam.set_lr(lr);
    net->train();
    const size_t batches = (n_train + bsz - 1) / bsz;
    std::unique_ptr<Progress> bar;
    if (!opts.quiet) {
      bar = std::make_unique<Progress>(opts.log_prefix + cfg.variant + " epoch " + std::to_string(epoch + 1) + "/" +
                                           std::to_string(cfg.epochs), batches);
    }
    double sum = 0, sum_all = 0, sum_active = 0;
    for (size_t b = 0; b < batches; ++b) {
      const size_t lo = b * bsz, n = std::min(bsz, n_train - lo);
      const torch::Tensor xb = view(x, lo * 136, {static_cast<int64_t>(n), 68, 2});
      const torch::Tensor yb = view(y, lo * k, {static_cast<int64_t>(n), static_cast<int64_t>(k)});
      auto [loss, all, active] = loss_terms(net->forward(xb), yb, cfg.loss_all, cfg.loss_active);
      loss.backward();
      adam.step();
      sum += loss.item<double>();
      sum_all += all.item<double>();
      sum_active += active.item<double>();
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
    {
      const std::vector<float> pv = run_net(net, lm, split.val, k);
      torch::NoGradGuard no_grad;
      const auto n = static_cast<int64_t>(split.val.size());
      auto [vl, va, vact] = loss_terms(view(pv, 0, {n, static_cast<int64_t>(k)}), view(val_truth, 0, {n, static_cast<int64_t>(k)}),
                                       cfg.loss_all, cfg.loss_active);
      e.val_loss = vl.item<double>();
      e.val_mse = va.item<double>();
    }
    report.log.push_back(e);
    report.train_seconds += seconds;
    spdlog::info("{}{} epoch {}/{}: loss {:.5f} (all {:.5f}, active {:.5f}), val loss {:.5f}, val mse {:.5f}, lr {:.3g}, "
                 "{:.0f} samples/s",
                 opts.log_prefix, cfg.variant, e.epoch, cfg.epochs, e.loss, e.loss_all, e.loss_active, e.val_loss,
                 e.val_mse, lr, e.samples_per_s);
    // Best first, then last, then the metadata that points at them: a kill in
    // between leaves the previous epoch's consistent state.
    if (e.val_loss < best_val) {
      best_val = e.val_loss;
      report.best_epoch = e.epoch;
      torch::serialize::OutputArchive a;
      net->save(a);
      write_file_atomic(files.best(), archive_bytes(a));
    }
    {
      torch::serialize::OutputArchive a, am, ao;
      net->save(am);
      adam.save(ao);
      a.write("model", am);
      a.write("optimizer", ao);
      write_file_atomic(files.last(), archive_bytes(a));
    }
    write_meta();
    write_file_atomic(files.log(), log_csv(report.log));
    write_curves(files.curves(), report.log, opts.out.filename().string() + " (" + cfg.variant + ")");
  }

  // Test-split figures of the best model.
  {
    torch::serialize::InputArchive a;
    load_archive(a, files.best());
    load_net(net, a, files.best(), cfg.variant);
  }
  const std::vector<float> pred = run_net(net, training_landmarks(d, "dataset"), split.test, k);
  report.test = weight_errors(d, split.test, pred);
  if (!opts.character.empty()) {
    const Character c = load_character(opts.character);
    add_reprojection(report.test, d, split.test, pred, c, regions.point_lists());
  }
  write_json(files.metrics(), evaluation_json(report.test, d.blendshape_names, regions.region_names()));
  std::string pt = "target,region_or_group,test_mse\n";
  for (size_t t = 0; t < k; ++t) {
    pt += d.blendshape_names[t] + "," + regions.source_name(regions.target_source[t]) + "," +
          std::to_string(report.test.per_target[t]) + "\n";
  }
  write_file_atomic(files.per_target(), pt);
  return report;
}

void set_torch_threads(int threads) { torch::set_num_threads(threads); }

struct Model::Impl {
  Variant variant;
  NetworkSizes sizes;
  std::string data_hash;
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
  try {
    impl_->variant = parse_variant(meta.at("variant"));
    impl_->names = meta.at("blendshape_names").get<std::vector<std::string>>();
    impl_->alignment = template_from(meta.at("alignment"));
    impl_->regions = parse_region_map(meta.at("regions_yaml"), run.string() + "/model.json regions", impl_->names);
    impl_->sizes = sizes_from(meta.at("network"));
    impl_->data_hash = meta.at("data_hash");
    impl_->net = LandmarkNet(impl_->variant, impl_->regions, impl_->sizes, impl_->alignment.size);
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
  check_finite({aligned, n * 136}, "predict: landmarks", 136);
  return run_net(impl_->net, aligned, n, impl_->names.size());
}

const std::vector<std::string>& Model::blendshape_names() const { return impl_->names; }
const face::AlignmentTemplate& Model::alignment() const { return impl_->alignment; }
const Split& Model::split() const { return impl_->split; }
Variant Model::variant() const { return impl_->variant; }
const RegionMap& Model::regions() const { return impl_->regions; }
const NetworkSizes& Model::sizes() const { return impl_->sizes; }
const std::string& Model::data_hash() const { return impl_->data_hash; }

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
