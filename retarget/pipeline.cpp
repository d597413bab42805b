#include "retarget/pipeline.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "datagen/reasonable.hpp"
#include "face/crops.hpp"
#include "face/detector.hpp"
#include "face/head_pose.hpp"
#include "train/image_module.hpp"
#include "train/trainer.hpp"

namespace fxr::retarget {
namespace {

using face::Points68;
using face::Vec2;

// Where the detector's box sits relative to the landmarks it led to, in units
// of the landmarks' spread: a box made from the previous frame's landmarks
// then looks to the shape predictor like one from the detector.
struct BoxModel {
  Vec2 offset{0, 0};
  float width = 0, height = 0;
};

void centre_and_spread(const Points68& p, Vec2& centre, float& spread) {
  centre = Vec2::Zero();
  for (const Vec2& q : p) centre += q;
  centre /= static_cast<float>(p.size());
  double s = 0;
  for (const Vec2& q : p) s += static_cast<double>((q - centre).squaredNorm());
  spread = static_cast<float>(std::sqrt(s / static_cast<double>(p.size())));
}

BoxModel box_model(const face::FaceBox& b, const Points68& p) {
  Vec2 c;
  float s = 0;
  centre_and_spread(p, c, s);
  if (s <= 0) return {};
  const Vec2 bc(0.5f * (b.left + b.right), 0.5f * (b.top + b.bottom));
  return {(bc - c) / s, (b.right - b.left) / s, (b.bottom - b.top) / s};
}

face::FaceBox box_from(const BoxModel& m, const Points68& p) {
  Vec2 c;
  float s = 0;
  centre_and_spread(p, c, s);
  const Vec2 bc = c + s * m.offset;
  return {bc.x() - 0.5f * s * m.width, bc.y() - 0.5f * s * m.height, bc.x() + 0.5f * s * m.width,
          bc.y() + 0.5f * s * m.height, 0.0};
}

Image crop(const Image& img, int x0, int y0, int w, int h) {
  Image out(w, h);
  for (int y = 0; y < h; ++y) {
    std::copy_n(img.at(x0, y0 + y), size_t(w) * 3, out.at(0, y));
  }
  return out;
}

// A 16x16 grey thumbnail of the box, zero-mean and unit-norm (all zeros when
// flat): consecutive frames of a tracked face correlate highly; a cut, a
// covered camera or a face that left do not.
using Thumb = std::array<float, 256>;
Thumb thumbnail(const Image& img, const face::FaceBox& b) {
  Thumb t{};
  double mean = 0;
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 16; ++x) {
      const int px = std::clamp(static_cast<int>(b.left + (static_cast<float>(x) + 0.5f) * b.width() / 16), 0, img.width - 1);
      const int py = std::clamp(static_cast<int>(b.top + (static_cast<float>(y) + 0.5f) * (b.bottom - b.top) / 16), 0,
                                img.height - 1);
      const uint8_t* c = img.at(px, py);
      t[size_t(y * 16 + x)] = 0.299f * c[0] + 0.587f * c[1] + 0.114f * c[2];
      mean += static_cast<double>(t[size_t(y * 16 + x)]);
    }
  }
  mean /= 256;
  double norm = 0;
  for (float& v : t) {
    v -= static_cast<float>(mean);
    norm += static_cast<double>(v) * static_cast<double>(v);
  }
  norm = std::sqrt(norm);
  for (float& v : t) v = norm > 1e-3 ? static_cast<float>(static_cast<double>(v) / norm) : 0.0f;
  return t;
}

double correlation(const Thumb& a, const Thumb& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += static_cast<double>(a[i]) * static_cast<double>(b[i]);
  return s;
}

// One eye's modules: a video's learn the actor (the gaze zero fixed when
// --calibrate measured it), a photo's read the face alone.
EyeModule eye_module(const RetargetOptions& o, Side side, bool photo, double fps) {
  EyeModule::Options m{o.blink_options, o.gaze_options, o.lid_options, photo, o.gaze == EyeSource::Geometric};
  m.down_hold = photo ? 1 : std::max(1, static_cast<int>(std::lround(0.25 * fps)));
  if (!photo && o.gaze_zero) {
    m.gaze.calibrate = false;
    m.gaze.zero = (*o.gaze_zero)[size_t(side)];
  }
  return EyeModule(side, m);
}

// The model's eyeBlink outputs (smoothed on their fall only: Ema).
std::vector<size_t> blink_targets(const std::vector<std::string>& names) {
  std::vector<size_t> out;
  for (const char* name : kEyeBlinkNames) {
    if (const auto i = index_of(names, name)) out.push_back(*i);
  }
  return out;
}

}  // namespace

BrowHold::BrowHold(const std::vector<std::string>& names) {
  for (size_t i = 0; i < names.size(); ++i) {
    if (!names[i].starts_with("brow")) continue;
    brows_.push_back(i);
    lowers_.push_back(names[i].starts_with("browDown"));
  }
}

void BrowHold::apply(std::span<float> weights, double blink) {
  if (blink > kShut && open_.size() == brows_.size()) {
    for (size_t k = 0; k < brows_.size(); ++k) {
      float& w = weights[brows_[k]];
      w = lowers_[k] ? std::max(w, open_[k]) : std::min(w, open_[k]);
    }
    return;
  }
  open_.resize(brows_.size());
  for (size_t k = 0; k < brows_.size(); ++k) open_[k] = weights[brows_[k]];
}

Ema::Ema(double alpha, std::vector<size_t> rise_at_once)
    : alpha_(static_cast<float>(alpha)), rise_at_once_(std::move(rise_at_once)) {
  if (!(alpha > 0 && alpha <= 1)) throw Error("--ema: alpha must be in (0, 1]");
}

void Ema::apply(std::span<float> x) {
  if (state_.size() != x.size()) {
    state_.assign(x.begin(), x.end());
    return;
  }
  for (size_t i = 0; i < x.size(); ++i) state_[i] += alpha_ * (x[i] - state_[i]);
  for (size_t i : rise_at_once_) {
    if (i < x.size()) state_[i] = std::max(state_[i], x[i]);
  }
  std::copy(state_.begin(), state_.end(), x.begin());
}

double ema_alpha_at(double alpha, double fps) {
  if (!(fps > 0) || alpha >= 1) return alpha;
  return 1.0 - std::pow(1.0 - alpha, 30.0 / fps);
}

double lip_gap(const Points68& p) {
  const auto eyes = static_cast<double>(face::eye_corner_distance(p));
  if (eyes <= 0) return 0;
  return static_cast<double>((p[67] - p[61]).norm() + (p[66] - p[62]).norm() + (p[65] - p[63]).norm()) / (3.0 * eyes);
}

struct Retargeter::Impl {
  const train::Model& model;
  RetargetOptions o;
  face::FaceDetector detector;
  const face::LandmarkPredictor& predictor;
  face::Model68 model68;
  datagen::ReasonableArray reasonable;
  std::optional<Refiner> refiner;
  std::optional<MouthCloseFold> fold;
  Ema ema, pose_ema;
  // The running straight ahead (RetargetOptions::running_straight_ahead):
  // yaw, pitch, roll medians in 0.1 degree bins.
  std::array<HistogramMedian, 3> ahead{HistogramMedian(-90, 90, 1800), HistogramMedian(-90, 90, 1800),
                                       HistogramMedian(-90, 90, 1800)};
  BrowHold brow_hold;
  std::array<EyeModule, 2> eyes, photo_eyes;  // [kLeft], [kRight]
  std::array<std::optional<size_t>, 2> blink_index, squint_index, wide_index;
  // kEyeLookNames' targets in the model, [side][direction].
  std::array<std::array<std::optional<size_t>, 4>, 2> look_index;
  struct CropReader {
    train::ImageModule module;
    std::vector<face::CropRegion> regions;  // the module's crops, in the model's template frame
    std::vector<size_t> targets;   // per crop its outputs' targets in the model's order, crop-major
    std::vector<char> used;        // per target: its reading replaces the network's
    std::vector<uint8_t> crops;
    // The actor's resting reading, as the refinement's rest offset (refine.hpp):
    // the module's outputs summed over the frames the refinement took as quiet.
    std::vector<double> rest_sum;
    double quiet = 0;
  };
  std::vector<CropReader> crop_readers;
  std::optional<Points68> previous;  // landmarks of the last frame with a face
  Thumb previous_thumb{};            // its face box's thumbnail
  BoxModel box_model;
  long since_check = 0;

  Impl(const train::Model& m, const Character& c, const RetargetOptions& opt, double fps,
       const face::LandmarkPredictor& p)
      : model(m),
        o(opt),
        predictor(p),
        model68(face::detector_landmarks(c, detector, predictor)),
        reasonable(datagen::ReasonableArray::load(opt.reasonable, m.blendshape_names())),
        ema(ema_alpha_at(opt.ema, fps), blink_targets(m.blendshape_names())),
        pose_ema(ema_alpha_at(opt.ema, fps)),
        brow_hold(m.blendshape_names()),
        eyes{eye_module(opt, kLeft, false, fps), eye_module(opt, kRight, false, fps)},
        photo_eyes{eye_module(opt, kLeft, true, fps), eye_module(opt, kRight, true, fps)} {
    const auto& names = m.blendshape_names();
    target_indices(c, names);  // throws unless the character has every one
    const bool eyes_module = std::any_of(opt.image_modules.begin(), opt.image_modules.end(),
                                         [](const auto& entry) { return entry.first == "eyes"; });
    if ((opt.blink == EyeSource::Module || opt.gaze == EyeSource::Module) && !eyes_module) {
      throw Error("blink or gaze from the eyes module, but no eyes module is given (--eyes module needs module_eyes.onnx)");
    }
    for (size_t s = 0; s < 2; ++s) {
      blink_index[s] = index_of(names, kEyeBlinkNames[s]);
      if (opt.lid_options.enabled) {
        squint_index[s] = index_of(names, kEyeSquintNames[s]);
        wide_index[s] = index_of(names, kEyeWideNames[s]);
      }
      for (size_t l = 0; l < 4; ++l) look_index[s][l] = index_of(names, kEyeLookNames[s][l]);
    }
    auto is_blink = [&](size_t i) { return blink_index[0] == i || blink_index[1] == i; };
    auto is_look = [&](size_t i) {
      for (const auto& side : look_index) {
        if (std::find(side.begin(), side.end(), i) != side.end()) return true;
      }
      return false;
    };
    if (opt.fold_mouth_close) fold = MouthCloseFold::make(c, names);
    for (const auto& [name, file] : opt.image_modules) {
      train::ImageModule module(file, name, m.character_record(), "--" + name + (name == "eyes" ? " geometric" : " network"));
      std::vector<size_t> targets;
      std::vector<char> used;
      for (const auto& crop : module.spec().targets) {
        for (const auto& t : crop) {
          const auto i = index_of(names, t);
          if (!i) throw Error(file.string() + ": the model has no " + t + " for the " + name + " module");
          targets.push_back(*i);
          // The eyes module's blink and looks stand where their source is it.
          used.push_back(!(is_blink(*i) && opt.blink != EyeSource::Module) && !(is_look(*i) && opt.gaze != EyeSource::Module));
        }
      }
      std::vector<face::CropRegion> regions;
      for (face::CropKind k : module.spec().crops) regions.push_back(face::crop_region(k, m.alignment()));
      const auto px = size_t(module.crop_size()) * size_t(module.crop_size());
      const size_t crops = regions.size(), n = targets.size();
      crop_readers.push_back({std::move(module), std::move(regions), std::move(targets), std::move(used),
                              std::vector<uint8_t>(px * crops), std::vector<double>(n, 0.0), 0});
    }
    std::vector<std::string> module_targets;
    for (const CropReader& r : crop_readers) {
      for (size_t k = 0; k < r.targets.size(); ++k) {
        if (r.used[k]) module_targets.push_back(names[r.targets[k]]);
      }
    }
    if (opt.refine) {
      refiner.emplace(c, names, refine_conventions(m.conventions_file(), "the model"), *opt.refine, module_targets);
    }
  }

  std::optional<face::FaceBox> detect_full(const Image& img) const {
    const double scale = o.detect_scale > 0 ? o.detect_scale : (img.width > 800 ? 0.5 : 1.0);
    return detector.detect(img, scale);
  }

  // The detector on a crop around the tracked box: is the face still there?
  std::optional<face::FaceBox> detect_near(const Image& img, const face::FaceBox& b) const {
    const float w = b.right - b.left, h = b.bottom - b.top;
    const int x0 = std::max(0, static_cast<int>(b.left - 0.6f * w)), y0 = std::max(0, static_cast<int>(b.top - 0.6f * h));
    const int x1 = std::min(img.width, static_cast<int>(b.right + 0.6f * w));
    const int y1 = std::min(img.height, static_cast<int>(b.bottom + 0.6f * h));
    if (x1 - x0 < 16 || y1 - y0 < 16) return std::nullopt;
    // A ~110 px face is what the 80 px HOG window finds fastest and best.
    const double scale = std::clamp(110.0 / static_cast<double>(std::max(1.0f, w)), 0.25, 2.0);
    auto found = detector.detect(crop(img, x0, y0, x1 - x0, y1 - y0), scale);
    if (!found) return std::nullopt;
    found->left += static_cast<float>(x0);
    found->right += static_cast<float>(x0);
    found->top += static_cast<float>(y0);
    found->bottom += static_cast<float>(y0);
    return found;
  }

  // The face box of this frame: from the previous landmarks while tracking,
  // from the detector when lost or due for a check.
  std::optional<face::FaceBox> face_box(const Image& img, bool& detected) {
    detected = false;
    if (previous) {
      const face::FaceBox tracked = box_from(box_model, *previous);
      const bool in_frame = tracked.left > -0.25f * tracked.width() && tracked.top > -0.25f * tracked.width() &&
                            tracked.right < static_cast<float>(img.width) + 0.25f * tracked.width() &&
                            tracked.bottom < static_cast<float>(img.height) + 0.25f * tracked.width();
      // Check with the detector every verify_every frames, and at once when
      // the box's content stops looking like the last frame's face.
      const bool similar = correlation(thumbnail(img, tracked), previous_thumb) > 0.6;
      if (in_frame && similar && ++since_check < o.verify_every) return tracked;
      since_check = 0;
      detected = true;
      if (in_frame) {
        if (auto near = detect_near(img, tracked)) return near;
      }
    }
    detected = true;
    since_check = 0;
    return detect_full(img);
  }

  // Landmarks to weights, eyes and pose for one face box; `photo`: this face
  // alone (eye priors, nothing learnt or smoothed).
  FrameResult analyse(const Image& img, const face::FaceBox& box, bool photo) {
    FrameResult r;
    r.found = true;
    r.box = box;
    r.landmarks = predictor.predict(img, box);
    // One alignment serves the network's input and the image modules' crops.
    const face::AlignmentTemplate& tmpl = model.alignment();
    const face::Similarity to_template = face::fit_similarity(r.landmarks, tmpl.points, tmpl.fit_indices);
    for (size_t j = 0; j < kNumLandmarks; ++j) r.network_input[j] = to_template.apply(r.landmarks[j]);
    if (o.landmark_offset) {
      for (size_t j = 0; j < kNumLandmarks; ++j) r.network_input[j] += (*o.landmark_offset)[j];
    }
    float aligned[2 * kNumLandmarks];
    face::write_points(r.network_input, aligned);
    r.weights = model.predict(aligned, 1);
    // The camera-relative pose first: the refinement's conventions and the
    // gaze module's parallax depend on it. A photo's camera is unknown (a
    // crop, a collage): the pose is the face's own, about the line of sight
    // through its centre, wherever it sits.
    const double f = o.focal > 0 ? o.focal : img.width;
    Vec2 centre(0.5f * static_cast<float>(img.width) - 0.5f, 0.5f * static_cast<float>(img.height) - 0.5f);
    if (photo) {
      centre = Vec2::Zero();
      for (const Vec2& q : r.landmarks) centre += q / static_cast<float>(kNumLandmarks);
    }
    const auto pose = face::estimate_pose(r.landmarks, model68, {f, centre.x(), centre.y()});
    // The image modules read their targets from this frame's crops, cut by
    // the landmarks' alignment as datagen cut the renders', before the
    // refinement, which holds them: the fit explains the landmarks' rest with
    // the other shapes (a raised upper lip is the lip module's, not a shrug's).
    for (CropReader& c : crop_readers) {
      if (photo && !c.module.spec().photos) continue;
      const auto size = c.module.crop_size();
      for (size_t k = 0; k < c.regions.size(); ++k) {
        face::cut_crop(img, to_template, c.regions[k], size, c.crops.data() + k * size_t(size) * size_t(size));
      }
      const std::vector<float> w = c.module.read(c.crops.data(), c.regions.size());
      for (size_t k = 0; k < c.targets.size(); ++k) {
        if (c.used[k]) r.weights[c.targets[k]] = w[k];
      }
    }
    // A jaw sealed by mouthClose is the smaller jaw alone (refine.hpp), in
    // photos too. A photo has no rest frames to learn its face's neutral
    // from: its fit takes the face's shape from identity modes, and without
    // them the network's reading stands (read against the character's own
    // face the fit takes identity for expression).
    if (fold) fold->apply(r.weights);
    if (refiner && (!photo || o.refine->identity_modes > 0)) {
      r.quiet = refiner->refine(aligned, pose.value_or(render::Pose{}), r.weights, !photo);
    }
    // In a video a module's reading on the refinement's quiet frames is this
    // face at rest (a round face reads as a slight puff), taken off as the
    // refinement takes its own.
    if (refiner && !photo && o.refine->rest_offset) {
      for (CropReader& c : crop_readers) {
        if (r.quiet) c.quiet += 1;
        for (size_t k = 0; k < c.targets.size(); ++k) {
          if (!c.used[k]) continue;
          float& v = r.weights[c.targets[k]];
          if (r.quiet) c.rest_sum[k] += static_cast<double>(v);
          v = static_cast<float>(off_rest(static_cast<double>(v), c.rest_sum[k], c.quiet, *o.refine));
        }
      }
    }

    std::array<EyeModule::Reading, 2> read;
    for (size_t s = 0; s < 2; ++s) read[s] = (photo ? photo_eyes : eyes)[s].read(img, r.landmarks, pose.value_or(render::Pose{}));
    if (o.conjugate_gaze) conjugate_gaze(read, r.landmarks);
    for (int s = 0; s < 2; ++s) {
      const EyeModule::Reading& e = read[size_t(s)];
      r.openness[size_t(s)] = e.openness;
      r.blink[size_t(s)] = e.blink;
      r.iris[size_t(s)] = e.iris;
      r.gaze[size_t(s)] = e.offset;
      if (const auto bi = blink_index[size_t(s)]) {
        if (o.blink == EyeSource::Geometric) {
          r.weights[*bi] = static_cast<float>(e.blink);
        } else {
          r.blink[size_t(s)] = r.weights[*bi];  // the network's or the eyes module's
        }
      }
      // The lids' squint and wide, in videos (a photo's network reading stands).
      if (const auto qi = squint_index[size_t(s)]; qi && !photo) r.weights[*qi] = static_cast<float>(e.squint);
      if (const auto wi = wide_index[size_t(s)]; wi && !photo) r.weights[*wi] = static_cast<float>(e.wide);
      if (o.gaze != EyeSource::Geometric) continue;
      const float values[4] = {e.gaze.in, e.gaze.out, e.gaze.up, e.gaze.down};
      for (int l = 0; l < 4; ++l) {
        if (const auto li = look_index[size_t(s)][size_t(l)]) r.weights[*li] = values[l];
      }
    }
    if (!photo) brow_hold.apply(r.weights, std::max(r.blink[0], r.blink[1]));
    if (o.postprocess) reasonable.apply(r.weights);

    if (pose) {
      r.camera_pose = r.pose = *pose;
      r.posed = true;
    }
    return r;
  }

  // Relative to a straight ahead, in the head's frame.
  static render::Pose relative(const std::optional<render::Pose>& ahead, const render::Pose& camera) {
    if (!ahead) return camera;
    return face::pose_from_rotation(render::pose_rotation(*ahead).transpose() * render::pose_rotation(camera));
  }

  FrameResult process(const Image& img) {
    bool detected = false;
    const auto box = face_box(img, detected);
    if (!box) {
      previous.reset();
      brow_hold.reset();
      ema.reset();
      pose_ema.reset();
      FrameResult r;
      r.detected = detected;
      return r;
    }
    FrameResult r = analyse(img, *box, false);
    r.detected = detected;
    if (r.detected) box_model = retarget::box_model(*box, r.landmarks);
    previous = r.landmarks;
    previous_thumb = thumbnail(img, box_from(box_model, r.landmarks));
    ema.apply(r.weights);
    if (r.posed) {
      float p[3] = {static_cast<float>(r.camera_pose.yaw_deg), static_cast<float>(r.camera_pose.pitch_deg),
                    static_cast<float>(r.camera_pose.roll_deg)};
      pose_ema.apply(p);
      r.camera_pose = {p[0], p[1], p[2]};
      std::optional<render::Pose> straight = o.straight_ahead;
      if (!straight && o.running_straight_ahead) {
        for (size_t k = 0; k < 3; ++k) ahead[k].add(p[k]);
        straight = render::Pose{ahead[0].value(), ahead[1].value(), ahead[2].value()};
      }
      r.pose = relative(straight, r.camera_pose);
    }
    return r;
  }

  std::vector<FrameResult> process_photo(const Image& img, bool all_faces) {
    std::vector<face::FaceBox> boxes = detector.detect_all(img, o.detect_scale > 0 ? o.detect_scale : (img.width > 800 ? 0.5 : 1.0));
    if (!all_faces && boxes.size() > 1) boxes.resize(1);
    std::vector<FrameResult> out;
    for (const auto& b : boxes) {
      out.push_back(analyse(img, b, true));
      out.back().detected = true;
      if (out.back().posed) out.back().pose = relative(o.photo_straight_ahead, out.back().camera_pose);
    }
    return out;
  }
};

Retargeter::Retargeter(const train::Model& model, const Character& character, const RetargetOptions& options,
                       double fps, const face::LandmarkPredictor& predictor)
    : impl_(std::make_unique<Impl>(model, character, options, fps, predictor)) {}
Retargeter::~Retargeter() = default;
FrameResult Retargeter::process(const Image& frame) { return impl_->process(frame); }
std::vector<FrameResult> Retargeter::process_photo(const Image& photo, bool all_faces) {
  return impl_->process_photo(photo, all_faces);
}

}  // namespace fxr::retarget
