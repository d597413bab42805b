#include "cli/train_commands.hpp"

#include <spdlog/spdlog.h>

#include <cstdio>
#include <numeric>

#include "cli/flags.hpp"
#include "core/atomic_file.hpp"
#include "core/dataset.hpp"
#include "core/error.hpp"
#include "core/resources.hpp"
#include "datagen/reasonable.hpp"
#include "train/ablation.hpp"
#include "train/conventions.hpp"
#include "train/image_module.hpp"
#include "train/onnx_export.hpp"
#include "train/trainer.hpp"

namespace fxr::cli {
namespace {

namespace fs = std::filesystem;

// Flags shared by train and ablate; they override the config file.
struct CommonArgs {
  std::string config, data, out, character, landmarks, conventions;
  int epochs = 0;
  double noise = -1;
  int64_t seed = -1;
  bool resume = false;

  void add(CLI::App* c) {
    c->add_option("--data", data, "Dataset .h5 (fxr datagen)")->required();
    c->add_option("--config", config, "Training config YAML (see configs/train.yaml; default: built-in)");
    c->add_option("--epochs", epochs, "Epochs (overrides the config)")->check(whole_number(1));
    c->add_option("--landmarks", landmarks,
                  "dataset (its /landmarks) | projected (/landmarks_projected) | mapped (projected, in the detector's "
                  "conventions: needs --conventions or the config's conventions key)");
    c->add_option("--conventions", conventions, "Detector conventions (fxr conventions fit): what --landmarks mapped maps through; with another source, kept in the run for retarget's --refine map");
    c->add_option("--noise", noise, "Training landmark noise, fraction of the eye-corner distance")
        ->check(number(0, 0.5));
    c->add_option("--seed", seed, "Seed for init, split, shuffle and noise")->check(whole_number(0));
    c->add_option("--character", character,
                  "Character the dataset was made with (reprojection metric; recorded in the run). Default: the "
                  "dataset's own, found by name and hash beside the dataset, in its characters/ folder or in "
                  "data/characters");
    c->add_flag("--resume", resume, "Continue the run in --out (same data and config) to the same result");
  }

  train::TrainConfig config_with_overrides() const {
    train::TrainConfig c = config.empty() ? train::default_train_config() : train::load_train_config(config);
    if (epochs) c.epochs = epochs;
    if (!landmarks.empty()) c.landmarks = train::parse_landmark_source(landmarks);
    if (!conventions.empty()) c.conventions = conventions;
    if (noise >= 0) c.noise_iod = noise;
    if (seed >= 0) c.seed = static_cast<uint64_t>(seed);
    return c;
  }
};

struct TrainArgs : CommonArgs {
  std::string variant;
  bool distributed = false;
  int timeout_s = 300;
};

struct PredictArgs {
  std::string model, data, out, split = "all", reasonable = "configs/reasonable.yaml", landmarks = "dataset";
  bool postprocess = false;
  size_t batch = 1024;
};

struct ExportArgs {
  std::string model, out, reasonable = "configs/reasonable.yaml";
  int opset = 13;
  bool postprocess = false;
};

struct ConventionsArgs {
  std::string data, out;
  train::ConventionsOptions options;
};

struct AblateArgs : CommonArgs {
  unsigned parallel = 2;
  std::string same_face, unseen, domain_conventions, reference = "scripts/reference_train.py";
};

void print_eval(const char* what, const train::Metrics& e) {
  std::printf("%s: %zu samples, weight MSE %.5f, active MSE %.5f, median R2 %.3f, %d learned targets (R2 > %g)",
              what, e.samples, e.mse_all, e.mse_active, e.median_r2, e.learned, train::kLearnedR2);
  if (e.reprojection >= 0) std::printf(", landmark reprojection %.3f px^2", e.reprojection);
  std::printf("\n");
}

void run_train(const TrainArgs& a) {
  train::TrainConfig cfg = a.config_with_overrides();
  if (!a.variant.empty()) cfg.variant = train::parse_variant(a.variant);
  train::validate(cfg);
  train::TrainOptions o;
  o.data = a.data;
  o.out = a.out;
  o.character = a.character;
  o.resume = a.resume;
  o.distributed = a.distributed;
  o.timeout_s = a.timeout_s;
  if (!a.character.empty() && !fs::exists(o.character)) {
    throw Error(a.character + ": no such character (needed for the reprojection metric)");
  }
  const train::TrainReport r = train::train(cfg, o);
  if (r.rank != 0) return;  // rank 0 reports for all
  std::printf("%s: %lld parameters, %zu epochs (best %d), %.0f s training\n", train::variant_name(cfg.variant).c_str(),
              static_cast<long long>(r.parameters), r.log.size(), r.best_epoch, r.train_seconds);
  print_eval("test split", r.test);
}

void run_export(const ExportArgs& a) {
  const train::Model m(a.model);
  train::ExportOptions o;
  o.opset = a.opset;
  o.with_postprocess = a.postprocess;
  if (a.postprocess) {
    const auto r = datagen::ReasonableArray::load(a.reasonable, m.blendshape_names());
    const int k = static_cast<int>(m.blendshape_names().size());
    for (int x = 0; x < k; ++x)
      for (int y = x + 1; y < k; ++y)
        if (!r.allowed(static_cast<size_t>(x), static_cast<size_t>(y))) o.forbidden_pairs.emplace_back(x, y);
  }
  train::export_onnx(m, a.out, o);
  spdlog::info("wrote {} ({} variant, opset {}{})", a.out, train::variant_name(m.variant()), a.opset,
               a.postprocess ? ", with Reasonable-Array post-processing" : "");
}

void run_predict(const PredictArgs& a) {
  // A run directory runs through libtorch, an .onnx file through OpenCV dnn.
  const bool onnx = fs::path(a.model).extension() == ".onnx";
  if (a.landmarks == "run" && onnx) {
    throw Error("--landmarks run needs a run directory (an .onnx file does not record its landmark source)");
  }
  std::unique_ptr<train::Model> m;
  std::unique_ptr<train::OnnxModel> om;
  if (onnx) {
    om = std::make_unique<train::OnnxModel>(a.model);
  } else {
    m = std::make_unique<train::Model>(a.model);
  }
  const std::vector<std::string>& names = onnx ? om->blendshape_names() : m->blendshape_names();
  const Dataset d = read_dataset(a.data);
  if (d.blendshape_names != names) {
    throw Error(a.data + ": its blendshapes differ from the model's (" + std::to_string(d.targets) + " vs " +
                std::to_string(names.size()) + ")");
  }
  check_writable(a.out);
  std::vector<size_t> samples;
  if (a.split == "all") {
    samples.resize(d.count);
    std::iota(samples.begin(), samples.end(), 0);
  } else {
    if (onnx) throw Error("--split needs a run directory (an .onnx file carries no split); use --split all");
    const auto& s = m->split();
    samples = a.split == "train" ? s.train : a.split == "val" ? s.val : s.test;
    if (samples.empty()) throw Error(a.model + ": the run has no '" + a.split + "' split");
    if (samples.back() >= d.count) throw Error(a.data + ": fewer samples than the run's split (another dataset?)");
  }
  // --landmarks run: as the run's trainer fed its test split (Model::inputs).
  const bool as_stored = a.landmarks == "dataset";
  std::vector<float> x = as_stored ? std::vector<float>(samples.size() * kLandmarkFloats) : m->inputs(d, a.data, samples);
  std::vector<float> truth(samples.size() * d.targets);
  std::vector<uint32_t> index;
  for (size_t s = 0; s < samples.size(); ++s) {
    if (as_stored) std::copy_n(&d.landmarks[samples[s] * kLandmarkFloats], kLandmarkFloats, &x[s * kLandmarkFloats]);
    std::copy_n(&d.weights[samples[s] * d.targets], d.targets, &truth[s * d.targets]);
    index.push_back(static_cast<uint32_t>(samples[s]));
  }
  std::vector<float> pred = onnx ? om->predict(x.data(), samples.size(), a.batch) : m->predict(x.data(), samples.size());
  if (a.postprocess) {  // the C++ Reasonable-Array zeroing, per sample
    const auto r = datagen::ReasonableArray::load(a.reasonable, names);
    std::vector<float> w(names.size());
    for (size_t s = 0; s < samples.size(); ++s) {
      std::copy_n(&pred[s * names.size()], names.size(), w.begin());
      r.apply(w);
      std::copy(w.begin(), w.end(), pred.begin() + static_cast<std::ptrdiff_t>(s * names.size()));
    }
  }
  write_predictions(a.out, d.blendshape_names, pred, truth, index, fs::absolute(a.model).string(),
                    fs::absolute(a.data).string());
  print_eval(("predictions (" + a.split + ")").c_str(), train::weight_errors(d, samples, pred));
  spdlog::info("wrote {}", a.out);
}

void run_conventions_fit(const ConventionsArgs& a) {
  check_writable(a.out);
  const Dataset d = read_dataset(a.data);
  train::Conventions c = [&] {
    try {
      return train::Conventions::fit(d, a.options);
    } catch (const Error& e) {
      throw Error(a.data + ": " + e.what());
    }
  }();
  const train::ConventionsReport& r = c.report();
  std::printf("conventions of %s: %zu samples; detector vs projected landmarks, mean distance in the 128 frame:\n",
              a.data.c_str(), r.samples);
  std::printf("  fitted on all:   %.3f px before, %.3f px after (offset: pose degree %d, %d shape modes)\n", r.before_px,
              r.after_px, a.options.pose_degree, a.options.shape_modes);
  if (r.held_out > 0) {
    std::printf("  held out (%zu samples of unseen identity blocks): %.3f px before, %.3f px after\n", r.held_out,
                r.held_out_before_px, r.held_out_after_px);
  }
  if (a.options.expression_free_noise) {
    std::printf("  residual noise model: full 136x136 covariance of the residual less its part linear in the true weights "
                "(%.3f px RMS per point, removed: the detector's under-response to the renders' expression), %.3f px RMS "
                "per point\n",
                r.expression_px, r.noise_px);
  } else {
    std::printf("  residual noise model: full 136x136 covariance, %.3f px RMS per point\n", r.noise_px);
  }
  c.save(a.out);
  spdlog::info("wrote {}", a.out);
}

void run_train_module(const train::ModuleTrainOptions& o) {
  const train::ModuleReport r = train::train_module(o);
  const train::ModuleSpec& spec = train::module_spec(o.module);
  std::string epochs;
  for (int e : r.best_epochs) epochs += (epochs.empty() ? "" : ", ") + std::to_string(e);
  std::printf("%s module: %lld parameters, %zu training crops, best epoch%s %s of %zu, %.0f s\n", spec.name.c_str(),
              static_cast<long long>(r.parameters), r.train_samples, r.best_epochs.size() > 1 ? "s" : "", epochs.c_str(),
              r.train_loss.size(), r.seconds);
  auto print_r2 = [&](const char* what, const std::vector<double>& r2) {
    std::printf("  %s", what);
    size_t i = 0;
    for (const auto& crop : spec.targets) {
      for (const auto& t : crop) std::printf(" %s %.3f", t.c_str(), r2[i++]);
    }
    std::printf("\n");
  };
  std::printf("  test split (%zu samples of unseen identities)\n", r.test_samples);
  print_r2(r.best_epochs.size() > 1 ? "R2 through the exported file (the members' mean):" : "R2 through the exported file:", r.test_r2);
  for (size_t k = 0; k < r.member_test_r2.size(); ++k) {
    print_r2(("member " + std::to_string(k + 1) + " alone:").c_str(), r.member_test_r2[k]);
  }
  spdlog::info("wrote {} (and its .json report and .png loss curves)", train::module_file(o.model_dir, spec.name).string());
}

}  // namespace

struct TrainCommands::Args {
  TrainArgs train;
  PredictArgs predict;
  ExportArgs export_onnx;
  AblateArgs ablate;
  ConventionsArgs conventions;
  train::ModuleTrainOptions module;
};

TrainCommands::~TrainCommands() = default;

TrainCommands::TrainCommands(CLI::App& app) : args_(std::make_unique<Args>()) {
  Args& a = *args_;
  auto* tr = app.add_subcommand("train", "Train a landmarks-to-weights network (none, conv or full)");
  a.train.add(tr);
  tr->add_option("--variant", a.train.variant, "none | conv | full (overrides the config; default full)");
  tr->add_option("-o,--out", a.train.out, "Run directory (model.json, best.pt, last.pt, log.csv, metrics.json)")
      ->required();
  tr->add_flag("--distributed", a.train.distributed,
               "Data-parallel over processes (Gloo over TCP): the ranks meet at MASTER_ADDR:MASTER_PORT with RANK and "
               "WORLD_SIZE, or as Slurm's srun tasks (the first node of the job); each takes its slice of every global "
               "batch of batch x ranks samples; rank 0 writes --out (see scripts/slurm/train.sbatch)");
  tr->add_option("--timeout", a.train.timeout_s,
                 "With --distributed: seconds to wait for the other ranks (to join, or at each step) before giving up")
      ->capture_default_str()
      ->check(whole_number(1, 86400));
  tr->callback([&a] { run_train(a.train); });

  auto* tm = app.add_subcommand("train-module", "Train an image module (puff, sneer, lip, eyes) on datagen --crops crops, into a model folder");
  tm->add_option("--data", a.module.data, "Dataset .h5 with crops (fxr datagen --crops cheeks,nose,eyes)")->required();
  tm->add_option("--module", a.module.module, "puff (each cheek's crop: its cheekPuff) | sneer (the nose crop: noseSneerLeft/Right) | lip (the "
                 "nose crop: mouthUpperUpLeft/Right) | eyes (each eye's crop: its blink and looks)")
      ->required();
  tm->add_option("--model", a.module.model_dir, "The landmark model's run directory the module joins (module_NAME.onnx)")
      ->required();
  tm->add_option("--epochs", a.module.epochs, "Epochs")->capture_default_str()->check(whole_number(1, 1000));
  tm->add_option("--batch", a.module.batch, "Batch size")->capture_default_str()->check(whole_number(1, 4096));
  tm->add_option("--width", a.module.width, "Channels of the first conv (then x2, x4, x4)")->capture_default_str()->check(whole_number(2, 256));
  tm->add_option("--members", a.module.members,
                 "Networks trained from different seeds on the same split, their mean the module's reading (trained "
                 "side by side, all at once, one thread each; each adds a network's time to every reading)")
      ->capture_default_str()
      ->check(whole_number(1, 16));
  tm->add_option("--lr", a.module.lr, "Adam learning rate (cosine to 0)")->capture_default_str()->check(number(1e-6, 1));
  tm->add_option("--seed", a.module.seed, "Seed for the split and the first member's init, shuffle and augmentation")->capture_default_str()->check(whole_number(0));
  tm->callback([&a] { run_train_module(a.module); });

  auto* pr = app.add_subcommand("predict", "Predict blendshape weights for a dataset with a trained model");
  pr->add_option("--model", a.predict.model, "Run directory made by fxr train (libtorch), or an .onnx file (OpenCV dnn)")
      ->required();
  pr->add_option("--data", a.predict.data, "Dataset .h5")->required();
  pr->add_option("-o,--out", a.predict.out, "Output .h5: /weights predicted, /truth, /index")->required();
  pr->add_option("--split", a.predict.split, "all | train | val | test (the run's split)")
      ->capture_default_str()
      ->check(CLI::IsMember({"all", "train", "val", "test"}));
  pr->add_option("--landmarks", a.predict.landmarks,
                 "dataset: the file's /landmarks as they are (a detector dataset: dlib on the renders, as a video is "
                 "read) | run: as the run's trainer scored its test split (its landmark source: projected, or mapped "
                 "through its conventions with the same seeded noise), so runs trained on other sets are compared "
                 "on one")
      ->capture_default_str()
      ->check(CLI::IsMember({"dataset", "run"}));
  pr->add_flag("--postprocess", a.predict.postprocess,
               "Zero the smaller weight of each active pair the Reasonable Array forbids");
  pr->add_option("--reasonable", a.predict.reasonable, "Reasonable Array for --postprocess (" + resource_search_text() + ")")->capture_default_str();
  pr->add_option("--batch", a.predict.batch, "Batch size for an .onnx model")->capture_default_str()->check(whole_number(1, 1 << 20));
  pr->callback([&a] { run_predict(a.predict); });

  auto* ex = app.add_subcommand("export-onnx", "Export a trained model to ONNX (checked, shape-inferred)");
  ex->add_option("--model", a.export_onnx.model, "Run directory made by fxr train")->required();
  ex->add_option("-o,--out", a.export_onnx.out, "Output .onnx (written atomically)")->required();
  ex->add_option("--opset", a.export_onnx.opset, "ONNX opset (the graph needs >= 11; libonnx knows <= 17)")
      ->capture_default_str()
      ->check(whole_number(11, 17));
  ex->add_flag("--with-postprocess", a.export_onnx.postprocess,
               "Append the Reasonable-Array zeroing (smaller weight of each forbidden active pair)");
  ex->add_option("--reasonable", a.export_onnx.reasonable, "Reasonable Array for --with-postprocess (" + resource_search_text() + ")")
      ->capture_default_str();
  ex->callback([&a] { run_export(a.export_onnx); });

  auto* cv = app.add_subcommand("conventions", "The detector's landmark conventions (for --landmarks mapped)");
  cv->require_subcommand(1);
  auto* fit = cv->add_subcommand("fit", "Fit where the detector puts the 68 points relative to the projected ones");
  fit->add_option("--data", a.conventions.data, "Dataset holding detector /landmarks and /landmarks_projected")->required();
  fit->add_option("-o,--out", a.conventions.out, "Output conventions .json (written atomically)")->required();
  fit->add_option("--pose-degree", a.conventions.options.pose_degree, "Degree of the offset's polynomial in head pose")
      ->capture_default_str()
      ->check(whole_number(0, 4));
  fit->add_option("--shape-modes", a.conventions.options.shape_modes,
                  "Principal components of the projected shape the offset is also linear in (0: pose only)")
      ->capture_default_str()
      ->check(whole_number(0, static_cast<int64_t>(kLandmarkFloats)));
  fit->add_option("--holdout", a.conventions.options.holdout, "Fraction of identity blocks held out for the report")
      ->capture_default_str()
      ->check(number(0, 0.9));
  fit->add_flag("--expression-free-noise", a.conventions.options.expression_free_noise,
                "The training noise's covariance of the residual less its part linear in the true weights (the "
                "detector's under-response to the renders' expression), not of the whole residual");
  fit->callback([&a] { run_conventions_fit(a.conventions); });

  auto* ab = app.add_subcommand("ablate", "Grouping ablation: none, conv, full + least-squares baseline");
  a.ablate.add(ab);
  ab->add_option("-o,--out", a.ablate.out, "Output folder (one run directory per variant, ablation.md/csv, curves.png)")
      ->required();
  ab->add_option("--reference-mlp", a.ablate.reference,
                 "Script of the plain-MLP reference (python3 + torch) for the table; none: skip it (" +
                     resource_search_text() + ")")
      ->capture_default_str();
  ab->add_option("--parallel", a.ablate.parallel, "Runs trained at once (one core each)")
      ->capture_default_str()
      ->check(whole_number(1, 16));
  auto* dom = ab->add_subcommand("domain", "Domain study: full trained on data differing in one factor, tested on unseen identities");
  dom->fallthrough();  // the ablate flags (--data, --out, ...) may follow `domain`
  dom->add_option("--unseen", a.ablate.unseen, "Test dataset of unseen identities (datagen with another --seed)")->required();
  dom->add_option("--same-face", a.ablate.same_face, "Dataset like --data but identity sigma 0 (row skipped without)");
  dom->add_option("--mapped-conventions", a.ablate.domain_conventions,
                  "Conventions for a row trained on --data's projected points mapped (row skipped without)");
  ab->callback([&a, dom] {
    AblateArgs x = a.ablate;
    // Every row needs the reprojection metric, so ablate keeps a fixed default.
    if (x.character.empty()) x.character = kDefaultCharacter;
    train::TrainConfig cfg = x.config_with_overrides();
    if (!fs::exists(x.character)) throw Error(x.character + ": no such character (needed for the reprojection metric)");
    if (dom->parsed()) {
      train::DomainOptions o{x.data, x.same_face, x.unseen, x.domain_conventions, x.out, x.character, cfg, x.resume,
                             x.parallel};
      train::run_domain(o);
    } else {
      train::AblationOptions o{x.data, x.out, x.character, cfg, x.resume, x.parallel,
                               x.reference == "none" ? fs::path() : fs::path(x.reference)};
      train::run_ablation(o);
    }
  });
}

}  // namespace fxr::cli
