#include "train/run_dir.hpp"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <cmath>
#include <sstream>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/image.hpp"
#include "train/inputs.hpp"

namespace fxr::train {

namespace fs = std::filesystem;
using json = nlohmann::json;

// One list of fields: model.json's "log" entries.
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE(EpochLog, epoch, loss, loss_all, loss_active, val_loss, val_mse, lr, samples_per_s,
                                   seconds)

json log_json(const std::vector<EpochLog>& log) { return log; }
std::vector<EpochLog> log_from(const json& a) {
  for (const json& e : a) {
    if (e.is_object() && e.contains("epoch")) whole_number(e["epoch"], "model.json: log epoch", 1, 1 << 30);
  }
  return a.get<std::vector<EpochLog>>();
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

json evaluation_json(const Metrics& e, const std::vector<std::string>& names,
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

std::string archive_bytes(torch::serialize::OutputArchive& a) {
  std::ostringstream s;
  a.save_to(s);
  return s.str();
}

void load_archive(torch::serialize::InputArchive& a, const fs::path& file, const CheckpointHashes& hashes) {
  load_archive_bytes(a, read_checkpoint(file, hashes), file);
}

// Loads parameters into `net`, naming the file when they do not fit.
void load_net(LandmarkNet& net, torch::serialize::InputArchive& a, const fs::path& file, const std::string& variant) {
  try {
    net->load(a);
  } catch (const std::exception&) {  // c10::Error, or a std one from a corrupt archive
    throw Error(file.string() + ": its parameters do not fit a '" + variant +
                "' network with these regions and sizes (a checkpoint of another variant?)");
  }
}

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

// Checkpoints staged by an epoch that model.json committed are renamed into
// place (the run stopped between the commit and the renames); others, of an
// epoch never committed, are removed.
void settle_staged(const RunFiles& files, const json& meta) {
  const int64_t done = integer_entry(meta, "epochs_done"), best = integer_entry(meta, "best_epoch");
  // The names first: renaming and removing while the folder is read is unspecified.
  std::vector<fs::path> entries;
  for (const auto& e : fs::directory_iterator(files.dir)) entries.push_back(e.path());
  for (const fs::path& entry : entries) {
    for (const fs::path& file : {files.last(), files.best()}) {
      if (!entry.filename().string().starts_with(RunFiles::staged_prefix(file))) continue;
      const bool committed = done > 0 && entry == files.staged(file, static_cast<size_t>(done)) &&
                             (file == files.last() || best == done);
      if (committed) {
        commit_temp(entry, file);
      } else {
        fs::remove(entry);
      }
    }
  }
}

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
  settle_staged(files, meta);
  if (const int64_t format = integer_entry(meta, "format"); format != kRunFormat) {
    throw Error(opts.out.string() + " holds a run of an older fxr (run format " + std::to_string(format) +
                "); train into a new directory");
  }
  if (meta.value("variant", "") != variant) {
    throw Error(opts.out.string() + " holds a '" + meta.value("variant", "?") + "' run, not '" + variant + "'");
  }
  if (meta.value("data_hash", "") != data_hash) throw Error(opts.out.string() + " was trained on another dataset");
  if (const int was = meta.contains("parts") ? whole_number(meta["parts"], files.model().string() + ": parts", 1, 1 << 20) : 1;
      was != parts) {
    throw Error(opts.out.string() + " was trained with steps of " + std::to_string(was) +
                " part(s) (ranks x accumulate); resume it with " + std::to_string(was) + ", not " +
                std::to_string(parts));
  }
  if (meta.value("config_key", "") != key) throw Error(opts.out.string() + " was trained with another config");
  if (fs::exists(files.last())) s.state = read_checkpoint(files.last(), checkpoint_hashes_from(meta, files.model()));
  return s;
}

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

void set_torch_threads(int threads) { torch::set_num_threads(threads); }

struct Model::Impl {
  RunMeta meta;
  LandmarkNet net{nullptr};
};

Model::Model(const fs::path& run) : impl_(std::make_unique<Impl>()) {
  const RunFiles files{run};
  impl_->meta = read_run_meta(files);
  const RunMeta& m = impl_->meta;
  impl_->net = LandmarkNet(m.variant, m.regions, m.sizes, m.output, m.alignment.size);
  if (!fs::exists(files.best())) throw Error(run.string() + ": no best.pt yet (training has not finished an epoch)");
  torch::serialize::InputArchive a;
  load_archive(a, files.best(), m.checkpoints);
  load_net(impl_->net, a, files.best(), variant_name(m.variant));
  impl_->net->eval();
}

Model::~Model() = default;
Model::Model(Model&&) noexcept = default;

std::vector<float> Model::predict(const float* aligned, size_t n) const {
  check_finite({aligned, n * kLandmarkFloats}, "predict: landmarks", kLandmarkFloats);
  return run_net(impl_->net, aligned, n, impl_->meta.names.size());
}

std::vector<float> Model::inputs(const Dataset& d, const std::string& what, const std::vector<size_t>& samples) const {
  const RunMeta& m = impl_->meta;
  // The config's text with what the command line set (landmarks, conventions
  // and seed are recorded apart from it); only the evaluation's settings matter.
  TrainConfig cfg;
  cfg.conventions_noise = parse_train_config(m.config_yaml, "model.json's config_yaml", ".").conventions_noise;
  cfg.landmarks = m.landmarks;
  cfg.seed = m.seed;
  std::unique_ptr<Conventions> conventions;
  if (cfg.landmarks == LandmarkSource::Mapped) {
    if (m.conventions_file.empty()) throw Error("model.json: mapped landmarks but no conventions file");
    conventions = std::make_unique<Conventions>(Conventions::load(m.conventions_file));
    conventions->check_dataset(d, what);
  }
  return RunInputs(d, cfg, m.alignment, conventions.get()).evaluation(samples, kTestStream);
}

const std::vector<std::string>& Model::blendshape_names() const { return impl_->meta.names; }
const face::AlignmentTemplate& Model::alignment() const { return impl_->meta.alignment; }
const Split& Model::split() const { return impl_->meta.split; }
const fs::path& Model::conventions_file() const { return impl_->meta.conventions_file; }
Variant Model::variant() const { return impl_->meta.variant; }
Output Model::output() const { return impl_->meta.output; }
const RegionMap& Model::regions() const { return impl_->meta.regions; }
const NetworkSizes& Model::sizes() const { return impl_->meta.sizes; }
const std::string& Model::data_hash() const { return impl_->meta.data_hash; }
const std::string& Model::character_record() const { return impl_->meta.character; }
const fs::path& Model::character_file() const { return impl_->meta.character_file; }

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
