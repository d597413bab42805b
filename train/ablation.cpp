#include "train/ablation.hpp"

#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <optional>
#include <numeric>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/image.hpp"
#include "core/parallel.hpp"
#include "core/resources.hpp"
#include "train/conventions.hpp"
#include "train/inputs.hpp"

namespace fxr::train {
namespace {

namespace fs = std::filesystem;

struct Job {
  std::string name;
  TrainConfig config;
  fs::path data;
  TrainReport report;
};

// Runs the jobs, `parallel` at a time; each trains on its own thread with one
// torch thread, so results are those of sequential runs.
void run_jobs(std::vector<Job>& jobs, const fs::path& out, const fs::path& character, bool resume, unsigned parallel) {
  WorkerPool pool(std::max(1u, parallel));
  pool.parallel_for(jobs.size(), [&](size_t j) {
    TrainOptions o;
    o.data = jobs[j].data;
    o.out = out / jobs[j].name;
    o.character = character;
    o.quiet = true;
    o.log_prefix = "[" + jobs[j].name + "] ";
    // A finished run is reused; an unfinished one continues.
    o.resume = resume;
    jobs[j].report = train(jobs[j].config, o);
  });
}

// Fixed-point with `digits` decimals ("%.*f").
std::string fmt(double v, int digits) {
  if (std::isnan(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

// " value |" (appended piecewise: GCC 12 warns falsely on the chained form).
std::string cell(double v, int digits) {
  std::string s = " ";
  s += fmt(v, digits);
  s += " |";
  return s;
}

Metrics reference(const Dataset& d, const std::vector<size_t>& samples, const std::vector<float>& pred,
                  const Character& c, const std::vector<std::vector<int>>& regions) {
  Metrics e = weight_errors(d, samples, pred);
  add_reprojection(e, d, samples, pred, c, regions);
  return e;
}

std::vector<float> mean_prediction(const Dataset& d, const std::vector<size_t>& train, size_t n) {
  const std::vector<double> mean = mean_weights(d, train);
  std::vector<float> out(n * d.targets);
  for (size_t s = 0; s < n; ++s)
    for (size_t t = 0; t < d.targets; ++t) out[s * d.targets + t] = static_cast<float>(mean[t]);
  return out;
}

const std::array<std::array<uint8_t, 3>, 6> kColours{{{31, 119, 180}, {255, 127, 14}, {44, 160, 44},
                                                      {214, 39, 40}, {148, 103, 189}, {140, 86, 75}}};

void write_curves(const fs::path& file, const std::vector<Job>& jobs, const std::string& title,
                  const std::string& loss) {
  std::vector<Curve> curves;
  for (size_t j = 0; j < jobs.size(); ++j) {
    Curve tr{jobs[j].name + " train", {}, {}, kColours[j % kColours.size()], false};
    Curve va{jobs[j].name + " val", {}, {}, kColours[j % kColours.size()], true};
    for (const auto& e : jobs[j].report.log) {
      tr.x.push_back(e.epoch);
      tr.y.push_back(std::max(e.loss, 1e-12));
      va.x.push_back(e.epoch);
      va.y.push_back(std::max(e.val_loss, 1e-12));
    }
    curves.push_back(tr);
    curves.push_back(va);
  }
  write_png(line_chart(curves, title, "epoch", loss, true), file);
}

// shell-quoted
std::string quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// The plain-MLP reference of scripts/reference_train.py on the run's split
// and landmark source (mapped through the run's own conventions file), as
// Metrics (its per-target MSE and R2; no reprojection).
struct Reference {
  Metrics test;
  int64_t parameters = 0;
  int epochs = 0;
  double seconds = 0;
};

Reference mlp_reference(const AblationOptions& opts, const Dataset& d) {
  const fs::path out = opts.out / "mlp_reference.json", log = opts.out / "mlp_reference.log";
  if (!(opts.resume && fs::exists(out))) {
    const fs::path run = opts.out / "full";
    // Debian's interpreter, where python3-torch and python3-h5py live (a
    // python3 earlier on PATH may lack them).
    std::string cmd = "/usr/bin/python3 " + quoted(resource_path(opts.reference_script).string()) + " mlp --data " + quoted(opts.data.string()) +
                      " --split " + quoted((run / "split.json").string()) + " --landmarks " +
                      landmark_source_name(opts.config.landmarks) + " --out " + quoted(out.string());
    if (opts.config.landmarks == LandmarkSource::Mapped) {
      cmd += " --conventions " + quoted((run / "conventions.json").string()) + " --conventions-noise " +
             fmt(opts.config.conventions_noise, 6);
    }
    spdlog::info("ablate: the plain-MLP reference ({})", opts.reference_script.string());
    if (std::system((cmd + " > " + quoted(log.string()) + " 2>&1").c_str()) != 0 || !fs::exists(out)) {
      std::string last = fs::exists(log) ? read_file(log) : "";
      while (!last.empty() && last.back() == '\n') last.pop_back();
      last = last.substr(last.find_last_of('\n') + 1);
      throw Error("ablate: the plain-MLP reference failed (" + last + "; see " + log.string() +
                  "); --reference-mlp none skips it");
    }
  }
  const nlohmann::json j = nlohmann::json::parse(read_file(out));
  Reference ref;
  ref.parameters = j.at("parameters");
  ref.epochs = j.at("epochs");
  ref.seconds = j.at("train_seconds");
  Metrics& e = ref.test;
  e.samples = j.at("samples");
  e.mse_all = j.at("mse_all");
  e.mse_active = j.at("mse_active");
  e.median_r2 = j.at("median_r2");
  e.learned = j.at("learned_targets");
  for (const auto& n : d.blendshape_names) {
    e.per_target.push_back(j.at("per_target_mse").at(n));
    const auto& r2 = j.at("per_target_r2").at(n);
    e.per_target_r2.push_back(r2.is_null() ? std::nan("") : r2.get<double>());
  }
  return ref;
}

}  // namespace

void run_ablation(const AblationOptions& opts) {
  fs::create_directories(opts.out);
  check_writable(opts.out / "ablation.md");
  if (opts.character.empty()) throw Error("ablate: the character is needed for the reprojection metric");
  const Character c = load_character(opts.character);
  std::vector<Job> jobs;
  for (Variant v : {Variant::None, Variant::Conv, Variant::Full}) {
    Job j{variant_name(v), opts.config, opts.data, {}};
    j.config.variant = v;
    jobs.push_back(j);
  }
  spdlog::info("ablate: training none, conv and full ({} epochs, {} at a time)", opts.config.epochs, opts.parallel);
  run_jobs(jobs, opts.out, opts.character, opts.resume, opts.parallel);

  // References on the same test split.
  const Dataset d = read_dataset(opts.data);
  const Split split = make_split(d, opts.config);
  const RegionMap region_map = Model(opts.out / "full").regions();
  const std::vector<std::string> region_names = region_map.region_names();
  const auto regions = region_map.point_lists();
  spdlog::info("ablate: least-squares baseline on {} test samples", split.test.size());
  const LeastSquaresBaseline ls(c);
  // Least squares reads what the networks read on the test split.
  std::unique_ptr<Conventions> conventions;
  if (opts.config.landmarks == LandmarkSource::Mapped) {
    conventions = std::make_unique<Conventions>(Conventions::load(opts.out / "full" / "conventions.json"));
  }
  const RunInputs inputs(d, opts.config, dataset_template(d), conventions.get());
  const std::vector<float> test_x = inputs.evaluation(split.test, kTestStream);
  std::vector<size_t> rows(split.test.size());
  std::iota(rows.begin(), rows.end(), 0);
  const std::vector<float> ls_pred = ls.solve_all(d, test_x, rows);
  const Metrics e_ls = reference(d, split.test, ls_pred, c, regions);
  const Metrics e_mean = reference(d, split.test, mean_prediction(d, split.train, split.test.size()), c, regions);
  std::optional<Reference> e_mlp;
  if (!opts.reference_script.empty()) e_mlp = mlp_reference(opts, d);

  std::string csv =
      "variant,parameters,epochs,train_seconds,test_mse,test_active_mse,median_r2,learned_targets,reprojection_px2\n";
  std::string md =
      "# Grouping ablation\n\n"
      "Dataset `" + opts.data.filename().string() + "` (" + std::to_string(d.count) + " samples, its landmarks: " +
      d.landmark_source + "; trained and tested on: " + landmark_source_name(opts.config.landmarks) +
      "), test split " + std::to_string(split.test.size()) +
      " samples of unseen identity blocks. R2 per target = 1 - MSE / variance on the test split; 'learned': "
      "targets with R2 > 0.5. Reprojection: the sample's face at its pose with predicted and with true weights, "
      "landmarks projected and aligned, mean squared distance in px^2 of the 128x128 frame.\n\n"
      "| variant | parameters | epochs (best) | train time | test MSE | active MSE | median R2 | learned | "
      "reprojection (px^2) |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
  auto row = [&](const std::string& name, const std::string& params, const std::string& epochs,
                 const std::string& seconds, const Metrics& e) {
    const std::string reproj = e.reprojection >= 0 ? fmt(e.reprojection, 3) : "-";
    csv += name + "," + params + "," + epochs + "," + seconds + "," + fmt(e.mse_all, 6) + "," +
           fmt(e.mse_active, 6) + "," + fmt(e.median_r2, 4) + "," + std::to_string(e.learned) + "," +
           (e.reprojection >= 0 ? fmt(e.reprojection, 4) : "") + "\n";
    md += "| " + name + " | " + params + " | " + epochs + " | " + (seconds.empty() ? "-" : seconds + " s") + " | " +
          fmt(e.mse_all, 5) + " | " + fmt(e.mse_active, 5) + " | " + fmt(e.median_r2, 3) + " | " +
          std::to_string(e.learned) + " | " + reproj + " |\n";
  };
  for (const auto& j : jobs) {
    const auto& r = j.report;
    row(j.name, std::to_string(r.parameters), std::to_string(r.log.size()) + " (" + std::to_string(r.best_epoch) + ")",
        fmt(r.train_seconds, 0), r.test);
  }
  if (e_mlp) {
    row("plain MLP (PyTorch reference)", std::to_string(e_mlp->parameters), std::to_string(e_mlp->epochs),
        fmt(e_mlp->seconds, 0), e_mlp->test);
  }
  row("least squares", "0", "", "", e_ls);
  row("mean weights", "0", "", "", e_mean);
  md += "\nReprojection error per region (px^2):\n\n| variant |";
  for (const auto& n : region_names) md += " " + n + " |";
  md += "\n|---|";
  for (size_t r = 0; r < region_names.size(); ++r) md += "---:|";
  md += "\n";
  auto region_row = [&](const std::string& name, const Metrics& e) {
    md += "| " + name + " |";
    for (double x : e.reprojection_per_region) md += cell(x, 3);
    md += "\n";
  };
  for (const auto& j : jobs) region_row(j.name, j.report.test);
  region_row("least squares", e_ls);
  region_row("mean weights", e_mean);
  // Which targets each model learns.
  md += "\nR2 per target on the test split (targets with variance there; sorted by full's):\n\n| target |";
  for (const auto& j : jobs) md += " " + j.name + " |";
  if (e_mlp) md += " plain MLP |";
  md += " least squares |\n|---|";
  for (size_t i = 0; i < jobs.size() + (e_mlp ? 2 : 1); ++i) md += "---:|";
  md += "\n";
  std::vector<size_t> order(d.targets);
  std::iota(order.begin(), order.end(), 0);
  const auto& full_r2 = jobs.back().report.test.per_target_r2;
  std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) {
    const double a = std::isnan(full_r2[x]) ? -1e9 : full_r2[x], b = std::isnan(full_r2[y]) ? -1e9 : full_r2[y];
    return a > b;
  });
  for (size_t t : order) {
    md += "| " + d.blendshape_names[t] + " |";
    for (const auto& j : jobs) md += cell(j.report.test.per_target_r2[t], 3);
    if (e_mlp) md += cell(e_mlp->test.per_target_r2[t], 3);
    md += cell(e_ls.per_target_r2[t], 3) + "\n";
  }
  write_file_atomic(opts.out / "ablation.csv", csv);
  write_file_atomic(opts.out / "ablation.md", md);
  write_curves(opts.out / "curves.png", jobs, "grouping ablation: train (solid) and validation (dashed) loss",
               loss_label(opts.config));
  spdlog::info("ablate: wrote {}", (opts.out / "ablation.md").string());
}

void run_domain(const DomainOptions& opts) {
  fs::create_directories(opts.out);
  check_writable(opts.out / "domain.md");
  if (opts.character.empty()) throw Error("ablate domain: the character is needed for the reprojection metric");
  const Character c = load_character(opts.character);
  const Dataset unseen = read_dataset(opts.unseen);
  std::vector<Job> jobs;
  std::vector<std::string> what;
  auto add = [&](const std::string& name, const std::string& description, const fs::path& data, TrainConfig cfg) {
    cfg.variant = Variant::Full;
    jobs.push_back({name, cfg, data, {}});
    what.push_back(description);
  };
  const std::string source = opts.config.landmarks == LandmarkSource::Dataset ? read_dataset(opts.data).landmark_source
                                                                              : landmark_source_name(opts.config.landmarks);
  add("reference", source + " landmarks, random identities, noise " + fmt(opts.config.noise_iod, 2), opts.data,
      opts.config);
  TrainConfig projected = opts.config;
  projected.landmarks = LandmarkSource::Projected;
  add("projected", "mesh-projected landmarks instead of detected ones", opts.data, projected);
  if (!opts.conventions.empty()) {
    TrainConfig mapped = opts.config;
    mapped.landmarks = LandmarkSource::Mapped;
    mapped.conventions = opts.conventions;
    add("mapped", "the same samples' projected landmarks in the detector's conventions (" +
                      opts.conventions.filename().string() + ", noise x" + fmt(mapped.conventions_noise, 2) + ")",
        opts.data, mapped);
  }
  if (!opts.same_face.empty()) add("one_face", "identity sigma 0 (the character's own face only)", opts.same_face, opts.config);
  TrainConfig noise = opts.config;
  noise.noise_iod = opts.config.noise_iod > 0 ? 0.0 : 0.03;
  add(noise.noise_iod > 0 ? "noise" : "no_noise",
      noise.noise_iod > 0 ? "landmark noise 0.03 of the eye-corner distance in training" : "no landmark noise in training",
      opts.data, noise);
  spdlog::info("ablate domain: training {} runs of full ({} epochs)", jobs.size(), opts.config.epochs);
  run_jobs(jobs, opts.out, opts.character, opts.resume, opts.parallel);

  std::vector<size_t> all(unseen.count);
  std::iota(all.begin(), all.end(), 0);
  std::vector<Metrics> evals;
  for (const auto& j : jobs) {
    const Model m(opts.out / j.name);
    if (m.blendshape_names() != unseen.blendshape_names) {
      throw Error(opts.unseen.string() + ": its blendshapes differ from the model's");
    }
    const std::vector<float> pred = m.predict(unseen.landmarks.data(), unseen.count);
    Metrics e = weight_errors(unseen, all, pred);
    add_reprojection(e, unseen, all, pred, c, m.regions().point_lists());
    evals.push_back(e);
  }
  std::string md =
      "# Domain study: one factor at a time\n\n"
      "`full` trained as in the ablation; every row differs from `reference` in one factor. Tested on `" +
      opts.unseen.filename().string() + "` (" + std::to_string(unseen.count) +
      " samples, identities drawn from another seed, never trained on; its detector landmarks are the input, as "
      "on real video).\n\n| run | what differs | val loss (own data) | unseen MSE | unseen active MSE | median R2 | "
      "learned | reprojection (px^2) |\n|---|---|---:|---:|---:|---:|---:|---:|\n";
  std::string csv = "run,unseen_mse,unseen_active_mse,median_r2,learned_targets,reprojection_px2\n";
  for (size_t j = 0; j < jobs.size(); ++j) {
    const auto& r = jobs[j].report;
    const double val = r.best_epoch > 0 ? r.log[static_cast<size_t>(r.best_epoch - 1)].val_loss : 0.0;
    md += "| " + jobs[j].name + " | " + what[j] + " | " + fmt(val, 5) + " | " + fmt(evals[j].mse_all, 5) +
          " | " + fmt(evals[j].mse_active, 5) + " | " + fmt(evals[j].median_r2, 3) + " | " +
          std::to_string(evals[j].learned) + " | " + fmt(evals[j].reprojection, 3) + " |\n";
    csv += jobs[j].name + "," + fmt(evals[j].mse_all, 6) + "," + fmt(evals[j].mse_active, 6) + "," +
           fmt(evals[j].median_r2, 4) + "," + std::to_string(evals[j].learned) + "," + fmt(evals[j].reprojection, 4) + "\n";
  }
  md += "\nPer-target R2 on the unseen identities:\n\n| target |";
  for (const auto& j : jobs) md += " " + j.name + " |";
  md += "\n|---|";
  for (size_t j = 0; j < jobs.size(); ++j) md += "---:|";
  md += "\n";
  for (size_t t = 0; t < unseen.targets; ++t) {
    md += "| " + unseen.blendshape_names[t] + " |";
    for (const auto& e : evals) md += cell(e.per_target_r2[t], 3);
    md += "\n";
  }
  write_file_atomic(opts.out / "domain.csv", csv);
  write_file_atomic(opts.out / "domain.md", md);
  write_curves(opts.out / "curves.png", jobs, "domain study (full): train (solid) and validation (dashed) loss",
               loss_label(opts.config));
  spdlog::info("ablate domain: wrote {}", (opts.out / "domain.md").string());
}

}  // namespace fxr::train
