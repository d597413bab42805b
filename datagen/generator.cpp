#include "datagen/generator.hpp"

#include <spdlog/spdlog.h>

#include <charconv>
#include <chrono>
#include <cstring>
#include <map>
#include <optional>
#include <type_traits>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/gltf_io.hpp"
#include "core/hash.hpp"
#include "core/image.hpp"
#include "core/parallel.hpp"
#include "core/progress.hpp"
#include "core/random.hpp"
#include "core/text.hpp"
#include "datagen/samplers.hpp"
#include "face/align.hpp"
#include "face/crops.hpp"
#include "face/detector.hpp"
#include "render/blender_backend.hpp"
#include "render/face_renderer.hpp"

namespace fxr::datagen {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr uint64_t kAttemptStreams = 64;        // stream = i * 64 + attempt
constexpr uint64_t kIdentityStream = 1ULL << 62;  // + block index
constexpr char kPartMagic[8] = {'F', 'X', 'R', 'B', 'L', 'K', '1', '\0'};

// Landmark regions for the generic (model-free) identity variation.
constexpr std::pair<int, int> kRegions[] = {{0, 17}, {17, 22}, {22, 27}, {27, 36}, {36, 42}, {42, 48}, {48, 68}};

// A face box like dlib's from the projected landmarks (fitted on 299 detector
// boxes of random renders: centre shifted up by 8.6% of the landmark extent,
// side 1.078 times it).
face::FaceBox box_from_landmarks(const face::Points68& p) {
  float x0 = 1e9f, x1 = -1e9f, y0 = 1e9f, y1 = -1e9f;
  for (const auto& q : p) {
    x0 = std::min(x0, q.x());
    x1 = std::max(x1, q.x());
    y0 = std::min(y0, q.y());
    y1 = std::max(y1, q.y());
  }
  const float s = std::max(x1 - x0, y1 - y0);
  const float cx = 0.5f * (x0 + x1) - 0.011f * s, cy = 0.5f * (y0 + y1) - 0.086f * s, half = 0.539f * s;
  return {cx - half, cy - half, cx + half, cy + half, 0.0};
}

struct Timings {
  double render = 0, detect = 0, predict = 0, align = 0, write = 0;
  size_t failures = 0;
  void add(const Timings& o) {
    render += o.render;
    detect += o.detect;
    predict += o.predict;
    align += o.align;
    write += o.write;
    failures += o.failures;
  }
};

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// Part files: a header, then the block's arrays in Dataset order.
struct PartHeader {
  char magic[8];
  uint64_t config_hash, block, first, count, targets;
};

size_t part_size(const Dataset& d) {
  size_t bytes = sizeof(PartHeader);
  d.for_each_field([&](const char*, const auto& v, const std::vector<size_t>& shape) {
    bytes += d.count * per_sample(shape) * sizeof(typename std::decay_t<decltype(v)>::value_type);
  });
  return bytes;
}

std::string encode_part(const Dataset& d, uint64_t hash, uint64_t block, uint64_t first) {
  PartHeader h{};
  std::memcpy(h.magic, kPartMagic, 8);
  h.config_hash = hash;
  h.block = block;
  h.first = first;
  h.count = d.count;
  h.targets = d.targets;
  std::string out(reinterpret_cast<const char*>(&h), sizeof h);
  d.for_each_field([&](const char*, const auto& v, const std::vector<size_t>&) {
    if (!v.empty()) out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(v[0]));
  });
  return out;
}

// `d` comes sized (count n, k targets, its crops).
Dataset decode_part(const fs::path& file, uint64_t hash, uint64_t block, uint64_t first, Dataset d) {
  const std::string in = read_file(file);
  const size_t n = d.count, k = d.targets;
  PartHeader h{};
  const bool sized = in.size() == part_size(d);
  if (in.size() >= sizeof h) std::memcpy(&h, in.data(), sizeof h);
  if (!sized || std::memcmp(h.magic, kPartMagic, 8) != 0 || h.block != block || h.first != first || h.count != n ||
      h.targets != k) {
    throw Error(file.string() + ": corrupt part file; delete it (or the whole .parts folder) and --resume again");
  }
  if (h.config_hash != hash) {
    throw Error(file.string() + ": made with another config, character or seed; --resume needs the same ones");
  }
  size_t pos = sizeof h;
  d.for_each_field([&](const char*, auto& v, const std::vector<size_t>&) {
    if (v.empty()) return;  // no crops: no bytes (and memcpy must not see its null data())
    std::memcpy(v.data(), in.data() + pos, v.size() * sizeof(v[0]));
    pos += v.size() * sizeof(v[0]);
  });
  return d;
}

// Copies sample `from` of src into slot `to` of dst (same targets).
void copy_sample(const Dataset& src, size_t from, Dataset& dst, size_t to) {
  Dataset::zip_fields(dst, src, [&](auto& d, const auto& s, const std::vector<size_t>& shape) {
    const size_t per = per_sample(shape);
    std::copy_n(s.begin() + static_cast<std::ptrdiff_t>(from * per), per, d.begin() + static_cast<std::ptrdiff_t>(to * per));
  });
}

}  // namespace

struct Generator::Impl {
  const Character& character;
  std::string character_name;
  fs::path character_file;  // what the Blender backend imports
  DatagenConfig cfg;
  ReasonableArray reasonable;
  PoseSampler poses;
  std::unique_ptr<ExpressionSampler> expressions;
  face::AlignmentTemplate tmpl;
  std::unique_ptr<face::LandmarkPredictor> predictor;
  std::vector<face::CropKind> crop_kinds;
  std::vector<face::CropRegion> crop_regions;  // in tmpl's frame
  uint64_t hash = 0;

  // n empty samples with this run's targets and crops.
  Dataset empty(size_t n) const {
    Dataset d;
    for (face::CropKind k : crop_kinds) d.crop_names.push_back(face::crop_name(k));
    if (!crop_kinds.empty()) d.crop_size = cfg.crop_size;
    d.resize(n, character.targets.size());
    return d;
  }

  bool needs_image() const {
    return cfg.landmarks == PointSource::Detector || cfg.face_box == PointSource::Detector || !crop_kinds.empty();
  }

  struct Worker {
    render::FaceRenderer renderer;
    face::FaceDetector detector;
    int64_t identity_block = -1;
    // The Blender backend renders a block's first draws in one process;
    // redraws after a detector miss are rendered one by one.
    std::unique_ptr<render::BlenderRenderer> blender;
    std::map<std::pair<uint64_t, int>, render::Frame> prerendered;  // (sample, attempt)
    Worker(const Character& c, const render::RenderConfig& rc) : renderer(c, rc) {}
  };

  std::unique_ptr<Worker> make_worker() const {
    render::RenderConfig rc = cfg.render;
    rc.threads = 1;  // parallel over samples, not pixels
    auto w = std::make_unique<Worker>(character, rc);
    if (rc.backend == "blender") w->blender = std::make_unique<render::BlenderRenderer>(w->renderer, character_file);
    return w;
  }

  // One sample's random draws for one attempt: depend only on (seed, i, attempt).
  struct Draw {
    render::Pose pose;
    Weights weights;
    uint64_t render_seed = 0;
    std::array<double, 3 * std::size(kRegions)> generic{};
  };
  Draw draw(uint64_t i, int attempt) const {
    Rng rng(cfg.seed, i * kAttemptStreams + static_cast<uint64_t>(attempt));
    Draw d;
    d.pose = poses.sample(rng);
    d.weights = expressions->sample(rng);
    d.render_seed = rng.next_u64();
    for (double& g : d.generic) g = rng.normal();
    return d;
  }

  // Blender backend: the first attempt of samples [lo, hi) (one identity
  // block) in one Blender process.
  void prerender(Worker& w, uint64_t lo, uint64_t hi, Timings& t, bool images) const {
    if (!w.blender || !(needs_image() || images) || lo >= hi) return;
    set_identity(w, block_of(lo));
    const auto t0 = Clock::now();
    std::vector<render::RenderRequest> requests;
    for (uint64_t i = lo; i < hi; ++i) {
      const Draw d = draw(i, 0);
      requests.push_back({d.weights, d.pose, d.render_seed});
    }
    std::vector<render::Frame> frames = w.blender->render(requests);
    w.prerendered.clear();
    for (uint64_t i = lo; i < hi; ++i) w.prerendered.emplace(std::pair{i, 0}, std::move(frames[i - lo]));
    t.render += since(t0);
  }

  render::Frame render_frame(Worker& w, uint64_t i, int attempt, const Draw& d) const {
    if (!w.blender) return w.renderer.render(d.weights, d.pose, d.render_seed);
    const auto it = w.prerendered.find({i, attempt});
    if (it == w.prerendered.end()) return std::move(w.blender->render({{d.weights, d.pose, d.render_seed}})[0]);
    render::Frame f = std::move(it->second);
    w.prerendered.erase(it);
    return f;
  }

  uint64_t block_of(uint64_t i) const { return identity_block(cfg, i); }

  void set_identity(Worker& w, uint64_t block) const {
    if (cfg.identity.sigma <= 0 || w.identity_block == static_cast<int64_t>(block)) return;
    w.renderer.set_face(identity_face(character, identity_coefficients(cfg, block, character.identity_modes.size())));
    w.identity_block = static_cast<int64_t>(block);
  }

  // Fills slot `slot` of d with sample i. Returns the image when asked.
  void make_sample(Worker& w, uint64_t i, Dataset& d, size_t slot, Timings& t, Image* image_out) const {
    const uint64_t block = block_of(i);
    set_identity(w, block);
    const size_t k = character.targets.size();
    for (int attempt = 0; attempt < cfg.max_attempts; ++attempt) {
      const Draw dr = draw(i, attempt);
      const render::Pose& pose = dr.pose;
      const Weights& weights = dr.weights;
      const auto& generic = dr.generic;

      auto t0 = Clock::now();
      render::Landmarks projected;
      Image image;
      if (needs_image() || image_out) {
        render::Frame f = render_frame(w, i, attempt, dr);
        projected = f.landmarks;
        image = std::move(f.image);
      } else {
        projected = w.renderer.project_landmarks(weights, pose);
      }
      t.render += since(t0);

      t0 = Clock::now();
      face::FaceBox box;
      if (cfg.face_box == PointSource::Detector) {
        // Scale the render so the face is about detect_face_px wide: dlib's
        // window is 80 px, and every pyramid level above that is wasted time.
        const double scale = std::clamp(cfg.detect_face_px / double(box_from_landmarks(projected.points).width()), 0.25, 2.0);
        const auto found = w.detector.detect(image, scale);
        t.detect += since(t0);
        if (!found) {
          ++t.failures;
          continue;  // a fresh draw replaces it; counted in /attempts
        }
        box = *found;
      } else {
        box = box_from_landmarks(projected.points);
      }
      face::Points68 source = projected.points;
      if (cfg.landmarks == PointSource::Detector) {
        t0 = Clock::now();
        source = predictor->predict(image, box);
        t.predict += since(t0);
      }

      t0 = Clock::now();
      // One similarity, fitted on the source points, maps both sets.
      const face::Similarity s = face::fit_similarity(source, tmpl.points, tmpl.fit_indices);
      face::Points68 a{}, ap{};
      for (size_t j = 0; j < kNumLandmarks; ++j) {
        a[j] = s.apply(source[j]);
        ap[j] = s.apply(projected.points[j]);
      }
      if (cfg.identity.generic_scale > 0 || cfg.identity.generic_offset > 0) {
        for (size_t r = 0; r < std::size(kRegions); ++r) {
          const auto [lo, hi] = kRegions[r];
          face::Vec2 centre = face::Vec2::Zero();
          for (int j = lo; j < hi; ++j) centre += a[size_t(j)];
          centre /= static_cast<float>(hi - lo);
          const float scale = static_cast<float>(1.0 + cfg.identity.generic_scale * generic[3 * r]);
          const face::Vec2 shift(static_cast<float>(cfg.identity.generic_offset * generic[3 * r + 1]),
                                 static_cast<float>(cfg.identity.generic_offset * generic[3 * r + 2]));
          for (int j = lo; j < hi; ++j) {
            a[size_t(j)] = centre + scale * (a[size_t(j)] - centre) + shift;
            ap[size_t(j)] = centre + scale * (ap[size_t(j)] - centre) + shift;
          }
        }
      }
      // The crops by the source points' alignment, as retarget cuts a frame's
      // (before the generic variation, which moves points, not the image).
      const size_t per_crop = size_t(cfg.crop_size) * size_t(cfg.crop_size);
      for (size_t c = 0; c < crop_kinds.size(); ++c) {
        face::cut_crop(image, s, crop_regions[c], cfg.crop_size,
                       d.crops.data() + (slot * crop_kinds.size() + c) * per_crop);
      }
      t.align += since(t0);

      for (size_t j = 0; j < kNumLandmarks; ++j) {
        const size_t o = slot * kLandmarkFloats + 2 * j;
        d.landmarks[o] = a[j].x();
        d.landmarks[o + 1] = a[j].y();
        d.landmarks_projected[o] = ap[j].x();
        d.landmarks_projected[o + 1] = ap[j].y();
        d.image_landmarks[o] = source[j].x();
        d.image_landmarks[o + 1] = source[j].y();
        d.image_landmarks_projected[o] = projected.points[j].x();
        d.image_landmarks_projected[o + 1] = projected.points[j].y();
        d.visible[slot * 68 + j] = projected.visible[j];
      }
      std::fill_n(d.weights.begin() + static_cast<std::ptrdiff_t>(slot * k), k, 0.0f);
      for (const auto& [t_idx, wt] : weights) d.weights[slot * k + t_idx] = wt;
      d.pose[slot * 3] = static_cast<float>(pose.yaw_deg);
      d.pose[slot * 3 + 1] = static_cast<float>(pose.pitch_deg);
      d.pose[slot * 3 + 2] = static_cast<float>(pose.roll_deg);
      d.face_box[slot * 4] = box.left;
      d.face_box[slot * 4 + 1] = box.top;
      d.face_box[slot * 4 + 2] = box.right;
      d.face_box[slot * 4 + 3] = box.bottom;
      d.attempts[slot] = static_cast<uint8_t>(attempt + 1);
      d.identity[slot] = static_cast<uint32_t>(cfg.identity.sigma > 0 ? block : 0);
      if (image_out) *image_out = std::move(image);
      return;
    }
    throw Error("sample " + std::to_string(i) + ": no face detected in " + std::to_string(cfg.max_attempts) +
                " draws (poses too extreme for the detector? raise max_attempts or narrow pose limits)");
  }

  void fill_attributes(Dataset& d) const {
    for (const auto& t : character.targets) d.blendshape_names.push_back(t.name);
    d.landmark_source = point_source_name(cfg.landmarks);
    d.face_box_source = point_source_name(cfg.face_box);
    d.character = character_name;
    d.config = cfg.source_text;
    d.config_dir = cfg.base_dir.string();
    d.seed = cfg.seed;
    d.total_count = static_cast<uint64_t>(cfg.count);
    d.image_size = cfg.image_size;
    d.align_size = tmpl.size;
    d.template_points.clear();
    for (const auto& p : tmpl.points) {
      d.template_points.push_back(p.x());
      d.template_points.push_back(p.y());
    }
    d.settings.clear();
    for_each_setting(cfg, [&](const std::string&, const auto& value, const char* record) {
      if constexpr (std::is_arithmetic_v<std::decay_t<decltype(value)>>) {
        if (record) d.settings[record] = static_cast<double>(value);
      }
    });
    // What the character's rules, the pose bank and the render settings came to.
    d.settings["forbidden_pairs"] = static_cast<double>(reasonable.forbidden_pairs());
    d.settings["requires_rules"] = static_cast<double>(reasonable.requires_rules().size());
    d.settings["pose_bank_size"] = static_cast<double>(poses.bank_size());
    d.settings["randomize_render"] = cfg.render.randomize.enabled ? 1.0 : 0.0;
  }
};

uint64_t identity_block(const DatagenConfig& cfg, uint64_t sample) {
  return sample / static_cast<uint64_t>(cfg.identity.every);
}

std::vector<double> identity_coefficients(const DatagenConfig& cfg, uint64_t block, size_t modes) {
  std::vector<double> coeffs(modes, 0.0);
  if (cfg.identity.sigma <= 0) return coeffs;
  Rng rng(cfg.seed, kIdentityStream + block);
  for (double& x : coeffs) x = rng.normal(0.0, cfg.identity.sigma);
  return coeffs;
}

Generator::Generator(const Character& c, const fs::path& character_file, DatagenConfig cfg)
    : impl_(std::make_unique<Impl>(Impl{c, "", {}, std::move(cfg), ReasonableArray(c.targets.size()),
                                        PoseSampler(PoseSpec{}), nullptr, {}, nullptr, {}, {}, 0})) {
  Impl& m = *impl_;
  validate(m.cfg);
  m.character_name = character_record(character_file);
  m.character_file = character_file;
  m.reasonable = ReasonableArray::load(m.cfg.expression.reasonable, c);
  m.poses = PoseSampler(m.cfg.pose);
  std::vector<size_t> boost;
  for (const std::string& name : split_commas(m.cfg.expression.boost)) {
    const auto it = std::find_if(c.targets.begin(), c.targets.end(), [&](const auto& t) { return t.name == name; });
    if (it == c.targets.end()) throw Error("datagen: expression.boost: the character has no blendshape '" + name + "'");
    boost.push_back(static_cast<size_t>(it - c.targets.begin()));
  }
  // A set's targets the character lacks are left out (the shipped config names
  // ARKit's brows; another character may have other shapes), with a warning.
  std::vector<std::vector<size_t>> together;
  std::string lacking;
  for (const std::string& set : split_commas(m.cfg.expression.together)) {
    std::vector<size_t> members;
    for (const std::string& name : split_on(set, '+')) {
      if (const auto t = c.find_target(name)) {
        members.push_back(*t);
      } else {
        lacking += (lacking.empty() ? "" : ", ") + name;
      }
    }
    if (members.size() > 1) together.push_back(std::move(members));
  }
  if (!lacking.empty()) {
    spdlog::warn("datagen: expression.together: the character has no {}; left out of their sets ({} set{} left)",
                 lacking, together.size(), together.size() == 1 ? "" : "s");
  }
  m.expressions =
      std::make_unique<ExpressionSampler>(m.cfg.expression, m.reasonable, std::move(boost), std::move(together));
  m.tmpl = face::make_template(c, m.cfg.align_size, m.cfg.align_margin, m.cfg.align_all_points);
  m.crop_kinds = face::parse_crop_list(m.cfg.crops);
  for (face::CropKind k : m.crop_kinds) m.crop_regions.push_back(face::crop_region(k, m.tmpl));
  if (m.cfg.identity.sigma > 0 && c.identity_modes.empty()) {
    // Imported without identity modes: every sample is the character's own
    // face, and the dataset's settings say so (identity_sigma 0).
    spdlog::warn("{}: no identity modes (only an ICT or --gltf import has them): every sample is the character's "
                 "own face (identity.sigma 0)", character_file.filename().string());
    m.cfg.identity.sigma = 0;
  }
  if (m.cfg.landmarks == PointSource::Detector) m.predictor = std::make_unique<face::LandmarkPredictor>();
  std::string key = m.cfg.source_text + "|" + std::to_string(m.cfg.count) + "|" + std::to_string(m.cfg.seed) + "|" +
                    point_source_name(m.cfg.landmarks) + "|" + point_source_name(m.cfg.face_box) + "|" +
                    std::to_string(m.cfg.image_size) + "|" + m.cfg.crops + "|" +
                    record_hash(m.character_name) + "|" + std::to_string(kDatasetFormatVersion);
  m.hash = fnv1a(key);
}

Generator::~Generator() = default;

size_t Generator::blocks() const {
  const auto e = static_cast<size_t>(impl_->cfg.identity.every);
  return (static_cast<size_t>(impl_->cfg.count) + e - 1) / e;
}

Generator::Sample Generator::sample(uint64_t index) {
  auto w = impl_->make_worker();
  Sample s;
  s.data = impl_->empty(1);
  impl_->fill_attributes(s.data);
  Timings t;
  impl_->make_sample(*w, index, s.data, 0, t, &s.image);
  return s;
}

RunReport Generator::run(const RunOptions& o) {
  Impl& m = *impl_;
  const auto start = Clock::now();
  if (o.shards < 1 || o.shard < 0 || o.shard >= o.shards) throw Error("--shard: K/M needs 0 <= K < M");
  const size_t e = static_cast<size_t>(m.cfg.identity.every), n_total = static_cast<size_t>(m.cfg.count);
  const size_t nb = blocks();
  const size_t b0 = nb * size_t(o.shard) / size_t(o.shards), b1 = nb * size_t(o.shard + 1) / size_t(o.shards);
  const size_t first = std::min(n_total, b0 * e), last = std::min(n_total, b1 * e);
  check_writable(o.out);
  if (!o.save_images.empty() && !fs::is_directory(o.save_images)) {
    throw Error("--save-images: " + o.save_images.string() + " is not a directory");
  }
  // The parts folder is the run's: its lock keeps a second datagen (or a
  // second --resume) out while this one writes.
  const fs::path parts = fs::path(o.out.string() + ".parts");
  const bool interrupted = fs::exists(parts);
  fs::create_directories(parts);
  const FileLock lock(parts / "lock", "fxr datagen (one run per output)");
  if (interrupted && !o.resume) {
    throw Error(parts.string() + " exists from an interrupted run: pass --resume to continue it, or delete it");
  }
  auto part_file = [&](size_t b) {
    char name[32];
    std::snprintf(name, sizeof name, "block-%08zu.bin", b);
    return parts / name;
  };
  auto block_range = [&](size_t b) { return std::pair{b * e, std::min(n_total, (b + 1) * e)}; };

  std::vector<size_t> todo;
  RunReport report;
  for (size_t b = b0; b < b1; ++b) {
    if (o.resume && fs::exists(part_file(b))) {
      const auto [lo, hi] = block_range(b);
      decode_part(part_file(b), m.hash, b, lo, m.empty(hi - lo));  // validates
      report.resumed += hi - lo;
    } else {
      todo.push_back(b);
    }
  }

  std::unique_ptr<Progress> progress;
  if (!o.quiet) progress = std::make_unique<Progress>("datagen", last - first, report.resumed);
  // One renderer and detector per worker, made for its first block and reused.
  // A failure stops the handing out of blocks; the part files written stay
  // for --resume.
  WorkerPool pool(o.threads);  // 0: one per core
  std::optional<OpenCvOneThread> one_opencv_thread;  // each worker is one core's
  if (pool.threads() > 1) one_opencv_thread.emplace();
  std::vector<decltype(m.make_worker())> workers(pool.threads());
  std::vector<Timings> timings(pool.threads());
  pool.parallel_for(todo.size(), [&](size_t job, unsigned worker) {
    if (!workers[worker]) workers[worker] = m.make_worker();
    auto& w = workers[worker];
    Timings& t = timings[worker];
    const size_t b = todo[job];
    const auto [lo, hi] = block_range(b);
    Dataset d = m.empty(hi - lo);
    m.prerender(*w, lo, hi, t, !o.save_images.empty());
    for (size_t i = lo; i < hi; ++i) {
      Image img;
      m.make_sample(*w, i, d, i - lo, t, o.save_images.empty() ? nullptr : &img);
      if (!o.save_images.empty()) {
        char name[32];
        std::snprintf(name, sizeof name, "sample_%07zu.png", i);
        write_png(img, o.save_images / name);
      }
      if (progress) progress->advance();
    }
    const auto t0 = Clock::now();
    write_file_atomic(part_file(b), encode_part(d, m.hash, b, lo));
    t.write += since(t0);
  });
  Timings total;
  for (const Timings& t : timings) total.add(t);
  if (progress) progress->finish();

  // Assemble the shard (or the whole set) from the part files, in order.
  const auto t0 = Clock::now();
  Dataset out = m.empty(last - first);
  m.fill_attributes(out);
  out.first_sample = first;
  for (size_t b = b0; b < b1; ++b) {
    const auto [lo, hi] = block_range(b);
    const Dataset part = decode_part(part_file(b), m.hash, b, lo, m.empty(hi - lo));
    for (size_t i = 0; i < part.count; ++i) copy_sample(part, i, out, lo - first + i);
  }
  write_dataset(out, o.out);
  fs::remove_all(parts);
  total.write += since(t0);

  report.samples = last - first;
  report.generated = report.samples - report.resumed;
  for (size_t i = 0; i < out.count; ++i) report.failed_attempts += out.attempts[i] - 1u;
  report.seconds = since(start);
  report.t_render = total.render;
  report.t_detect = total.detect;
  report.t_predict = total.predict;
  report.t_align = total.align;
  report.t_write = total.write;
  return report;
}

std::pair<int, int> parse_shard(const std::string& text) {
  const size_t slash = text.find('/');
  int k = -1, m = -1;
  bool ok = slash != std::string::npos;
  if (ok) {
    const auto [p1, e1] = std::from_chars(text.data(), text.data() + slash, k);
    const auto [p2, e2] = std::from_chars(text.data() + slash + 1, text.data() + text.size(), m);
    ok = e1 == std::errc() && e2 == std::errc() && p1 == text.data() + slash && p2 == text.data() + text.size();
  }
  if (!ok || m < 1 || k < 0 || k >= m) throw Error("--shard: '" + text + "' is not K/M with 0 <= K < M");
  return {k, m};
}

void merge_shards(const std::vector<fs::path>& files, const fs::path& out) {
  if (files.empty()) throw Error("datagen merge: no shard files given");
  check_writable(out);
  // Sorted with their names, so an error names the file at fault.
  std::vector<std::pair<Dataset, fs::path>> read;
  for (const auto& f : files) read.emplace_back(read_dataset(f), f);
  std::sort(read.begin(), read.end(), [](const auto& a, const auto& b) { return a.first.first_sample < b.first.first_sample; });
  std::vector<Dataset> shards;
  std::vector<fs::path> names;
  for (auto& [d, f] : read) {
    shards.push_back(std::move(d));
    names.push_back(f);
  }
  Dataset merged = shards[0];
  uint64_t expect = shards[0].count;
  if (shards[0].first_sample != 0) throw Error("datagen merge: no shard starts at sample 0 (shard 0 missing?)");
  for (size_t i = 1; i < shards.size(); ++i) {
    const Dataset& s = shards[i];
    if (s.config != merged.config || s.config_dir != merged.config_dir || s.seed != merged.seed || s.character != merged.character ||
        s.total_count != merged.total_count || s.landmark_source != merged.landmark_source ||
        s.face_box_source != merged.face_box_source) {
      throw Error("datagen merge: " + names[i].string() + " comes from another run (config, seed or character differ)");
    }
    if (s.first_sample != expect) {
      throw Error("datagen merge: samples " + std::to_string(expect) + ".. are missing (or a shard is repeated)");
    }
    merged.append(s);
    expect += s.count;
  }
  if (expect != merged.total_count) {
    throw Error("datagen merge: the shards hold " + std::to_string(expect) + " of " +
                std::to_string(merged.total_count) + " samples");
  }
  write_dataset(merged, out);
}

}  // namespace fxr::datagen
