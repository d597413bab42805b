#include "cli/data_commands.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "cli/flags.hpp"
#include "core/atomic_file.hpp"
#include "core/dataset.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/image.hpp"
#include "core/progress.hpp"
#include "core/resources.hpp"
#include "core/video.hpp"
#include "face/detector.hpp"
#include "face/head_pose.hpp"
#include "datagen/dataset_stats.hpp"
#include "datagen/generator.hpp"
#include "datagen/pose_bank.hpp"

namespace fxr::cli {
namespace {

namespace fs = std::filesystem;

struct DatagenArgs {
  std::string config, character = kDefaultCharacter, out = "data/ds.h5", shard, landmarks, save_images, crops;
  int count = 0;
  int64_t seed = -1;
  bool resume = false;
  unsigned threads = 0;
};

datagen::DatagenConfig effective_config(const DatagenArgs& a) {
  datagen::DatagenConfig cfg = a.config.empty() ? datagen::default_datagen_config() : datagen::load_datagen_config(a.config);
  if (a.count) cfg.count = a.count;
  if (a.seed >= 0) cfg.seed = static_cast<uint64_t>(a.seed);
  if (!a.landmarks.empty()) {
    if (a.landmarks == "projected") {
      cfg.landmarks = cfg.face_box = datagen::PointSource::Projected;  // nothing to detect: the fast path
    } else if (a.landmarks == "detector" || a.landmarks == "both") {
      cfg.landmarks = datagen::PointSource::Detector;  // both sets are always stored
    } else {
      throw Error("--landmarks: '" + a.landmarks + "' is not detector, projected or both");
    }
  }
  if (!a.crops.empty()) cfg.crops = a.crops;
  datagen::validate(cfg);
  return cfg;
}

void run_datagen(const DatagenArgs& a) {
  datagen::DatagenConfig cfg = effective_config(a);
  // CLI overrides become part of the recorded config, so shards, resume and
  // `dataset show` see the same settings.
  cfg.source_text = datagen::recorded_config_text(cfg);
  check_writable(a.out);
  if (!fs::exists(a.character)) {
    throw Error(a.character + ": no such file (--character; relative paths are from the current folder: run " +
                "fxr character import, or pass the .glb)");
  }
  const Character c = load_character(a.character);
  datagen::Generator gen(c, a.character, cfg);
  datagen::RunOptions o;
  o.out = a.out;
  if (!a.shard.empty()) std::tie(o.shard, o.shards) = datagen::parse_shard(a.shard);
  o.resume = a.resume;
  o.save_images = a.save_images;
  o.threads = a.threads;
  spdlog::info("datagen: {} samples{} -> {} (landmarks {}, face box {}, identity sigma {})", cfg.count,
               o.shards > 1 ? " (shard " + a.shard + ")" : "", a.out, datagen::point_source_name(cfg.landmarks),
               datagen::point_source_name(cfg.face_box), c.identity_modes.empty() ? 0.0 : cfg.identity.sigma);
  const datagen::RunReport r = gen.run(o);
  spdlog::info("wrote {}: {} samples ({} resumed) in {:.1f} s, {:.0f} samples/s; detector misses replaced: {}",
               a.out, r.samples, r.resumed, r.seconds, r.generated / std::max(1e-9, r.seconds), r.failed_attempts);
  const double busy = r.t_render + r.t_detect + r.t_predict + r.t_align + r.t_write;
  if (busy > 0) {
    spdlog::info("time split: render {:.0f}%, detect {:.0f}%, predict {:.0f}%, align {:.0f}%, write {:.0f}%",
                 100 * r.t_render / busy, 100 * r.t_detect / busy, 100 * r.t_predict / busy,
                 100 * r.t_align / busy, 100 * r.t_write / busy);
  }
}

void run_info(const std::string& file) { std::fputs(datagen::dataset_report(read_dataset(file), file).c_str(), stdout); }

struct ShowArgs {
  std::string file, out, character = kDefaultCharacter;
  std::vector<size_t> indices{0};
};

void run_show(const ShowArgs& a) {
  check_writable(a.out);
  const Dataset d = read_dataset(a.file);
  for (size_t idx : a.indices) {
    if (idx < d.first_sample || idx >= d.first_sample + d.count) {
      throw Error("--index " + std::to_string(idx) + ": the dataset holds samples " + std::to_string(d.first_sample) +
                  "-" + std::to_string(d.first_sample + d.count - 1));
    }
  }
  const Character c = load_character(a.character);
  const datagen::DatagenConfig cfg = datagen::parse_datagen_config(d.config, a.file + ":config", d.config_dir);
  datagen::Generator gen(c, a.character, cfg);
  std::vector<Image> tiles;
  std::vector<std::string> captions;
  for (size_t idx : a.indices) {
    datagen::Generator::Sample s = gen.sample(idx);
    const size_t row = idx - d.first_sample;
    // The regenerated sample must be the stored one (same seed, same code).
    float worst = 0;
    for (size_t j = 0; j < kLandmarkFloats; ++j) {
      worst = std::max(worst, std::abs(s.data.landmarks[j] - d.landmarks[row * kLandmarkFloats + j]));
    }
    if (worst > 1e-4f) spdlog::warn("sample {} regenerates {:.3f} px away from the stored one (other fxr version?)", idx, worst);
    Image img = s.image;
    std::array<Eigen::Vector2f, 68> det, proj;
    constexpr std::array<uint8_t, 3> green{40, 255, 40}, red{255, 60, 60}, grey{150, 150, 150};
    for (size_t j = 0; j < 68; ++j) {
      det[j] = landmark(d.image_landmarks, row, j);
      proj[j] = landmark(d.image_landmarks_projected, row, j);
    }
    draw_points(img, proj, green, 1);
    draw_points(img, det, red, 1);
    // Aligned view: the 128 frame scaled to the image height.
    const int size = img.height;
    Image aligned(size, size, 30);
    const float f = static_cast<float>(size) / static_cast<float>(d.align_size);
    std::array<Eigen::Vector2f, 68> adet, aproj, tmpl;
    for (size_t j = 0; j < 68; ++j) {
      adet[j] = f * landmark(d.landmarks, row, j);
      aproj[j] = f * landmark(d.landmarks_projected, row, j);
      tmpl[j] = f * landmark(d.template_points, 0, j);
    }
    draw_points(aligned, tmpl, grey, 1);
    draw_points(aligned, aproj, green, 2);
    draw_points(aligned, adet, red, 2);
    tiles.push_back(std::move(img));
    tiles.push_back(std::move(aligned));
    std::string active;
    for (size_t t = 0; t < d.targets; ++t) {
      const float w = d.weights[row * d.targets + t];
      if (w > 0 && active.size() < 30) {
        char buf[64];
        std::snprintf(buf, sizeof buf, "%s%s %.2f", active.empty() ? "" : ", ", d.blendshape_names[t].c_str(), double(w));
        active += buf;
      }
    }
    char pose[96];
    std::snprintf(pose, sizeof pose, "#%zu pose %.0f,%.0f,%.0f", idx, double(d.pose[row * 3]), double(d.pose[row * 3 + 1]),
                  double(d.pose[row * 3 + 2]));
    captions.push_back(pose);
    captions.push_back(active.empty() ? "neutral" : active);
  }
  const int columns = static_cast<int>(std::min<size_t>(4, 2 * a.indices.size()));
  write_png(contact_sheet(tiles, captions, columns,
                          fs::path(a.file).filename().string() + ": projected (green), " + d.landmark_source +
                              " (red); aligned frame, grey = template"),
            a.out);
  spdlog::info("wrote {}", a.out);
}

struct PosesArgs {
  std::string input, out, character = kDefaultCharacter;
  double focal = 0;
};

void run_poses(const PosesArgs& a) {
  check_writable(a.out);
  const Character c = load_character(a.character);
  const datagen::PoseEstimates e = datagen::estimate_poses(a.input, c, a.focal);
  write_file_atomic(a.out, datagen::pose_bank_csv(e.poses));
  spdlog::info("wrote {}: {} poses from {} frames ({} without a face)", a.out, e.poses.size(), e.frames,
               e.frames - e.poses.size());
}

}  // namespace

struct DataCommands::Args {
  DatagenArgs datagen;
  std::string merge_out;
  std::vector<std::string> merge_in;
  std::string info_file, rehash_file;
  ShowArgs show;
  PosesArgs poses;
};

DataCommands::~DataCommands() = default;

DataCommands::DataCommands(CLI::App& app) : args_(std::make_unique<Args>()) {
  Args& a = *args_;
  auto* dg = app.add_subcommand("datagen", "Generate the synthetic training set (HDF5)");
  dg->add_option("--config", a.datagen.config, "Datagen config YAML (see configs/datagen.yaml; default: built-in)");
  dg->add_option("--character", a.datagen.character, "Character .glb (fxr character import; relative to the current folder)")
      ->capture_default_str();
  dg->add_option("--count", a.datagen.count, "Samples (overrides the config)")->check(whole_number(1));
  dg->add_option("-o,--out", a.datagen.out, "Output .h5 (written atomically)")->capture_default_str();
  dg->add_option("--seed", a.datagen.seed, "Seed (overrides the config); sample i depends only on (seed, i)")
      ->check(whole_number(0));
  dg->add_option("--shard", a.datagen.shard, "Generate only shard K of M (K/M); join with `fxr datagen merge`");
  dg->add_flag("--resume", a.datagen.resume, "Continue an interrupted run from its .parts folder");
  dg->add_option("--landmarks", a.datagen.landmarks,
                 "detector (dlib on the render, the default) | projected (mesh landmarks, no render) | both\n"
                 "(= detector; the projected set is always stored beside)");
  dg->add_option("--crops", a.datagen.crops,
                 "Also store grey image crops for the image modules: eyes,cheeks,nose (any of them; overrides the config)");
  dg->add_option("--save-images", a.datagen.save_images, "Also write every render as PNG into this folder");
  dg->add_option("--threads", a.datagen.threads, "Worker threads (default: all cores)")->check(whole_number(0, 1024));
  auto* merge = dg->add_subcommand("merge", "Join shard files into the dataset one run would write");
  merge->add_option("-o,--out", a.merge_out, "Output .h5")->required();
  merge->add_option("shards", a.merge_in, "Shard .h5 files (any order)")->required();
  merge->callback([&a] {
    std::vector<fs::path> files(a.merge_in.begin(), a.merge_in.end());
    datagen::merge_shards(files, a.merge_out);
    spdlog::info("wrote {}", a.merge_out);
  });
  dg->callback([&a, merge] {
    if (!merge->parsed()) run_datagen(a.datagen);
  });

  auto* ds = app.add_subcommand("dataset", "Inspect a dataset, or accept an edit of one");
  ds->require_subcommand(1);
  auto* info = ds->add_subcommand("info", "Counts, activation rates, pose ranges, detector statistics");
  info->add_option("file", a.info_file, "Dataset .h5")->required();
  info->callback([&a] { run_info(a.info_file); });
  auto* rehash = ds->add_subcommand(
      "rehash", "Accept a dataset edited in place (h5py): rewrite it as fxr writes it, with a new seal (checksum); "
                "only fxr's fields are kept");
  rehash->add_option("file", a.rehash_file, "Dataset .h5")->required();
  rehash->callback([&a] {
    // Seal::Ignore: the user vouches for the edit; libhdf5 reads it as it is.
    write_dataset(read_dataset(a.rehash_file, Seal::Ignore), a.rehash_file);
    spdlog::info("wrote {}", a.rehash_file);
  });
  auto* show = ds->add_subcommand("show", "Picture of samples: render, landmarks, aligned view");
  show->add_option("file", a.show.file, "Dataset .h5")->required();
  show->add_option("--index", a.show.indices, "Sample indices (several allowed)")->capture_default_str()->check(whole_number(0));
  show->add_option("-o,--output", a.show.out, "Output .png")->required();
  show->add_option("--character", a.show.character, "The character the dataset was made with")->capture_default_str();
  show->callback([&a] { run_show(a.show); });

  auto* poses = app.add_subcommand("poses", "Head-pose banks from real footage");
  poses->require_subcommand(1);
  auto* est = poses->add_subcommand("estimate", "Estimate head poses (face stage + PnP) into a CSV pose bank");
  est->add_option("--input", a.poses.input, "Video file, image, or folder of images")->required();
  est->add_option("-o,--output", a.poses.out, "Output CSV (yaw,pitch,roll in degrees)")->required();
  est->add_option("--character", a.poses.character, "Character whose 3D landmarks PnP fits")->capture_default_str();
  est->add_option("--focal", a.poses.focal, "Focal length in pixels (default: the image width)")->check(positive_number());
  est->callback([&a] { run_poses(a.poses); });
}

}  // namespace fxr::cli
