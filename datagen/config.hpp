#pragma once
// The datagen configuration (configs/datagen.yaml documents every key; the
// struct defaults are the built-in defaults). Recorded verbatim in the dataset.
// One list of settings (for_each_setting) drives parsing and the numeric
// settings a dataset records, so a new key is added in one place.
#include <filesystem>
#include <string>
#include <vector>

#include "render/render_config.hpp"

namespace fxr::datagen {

// Where a sample's landmarks, or its face box, come from: dlib on the render,
// or the mesh's own projected points.
enum class PointSource { Detector, Projected };
std::string point_source_name(PointSource s);  // "detector" | "projected"
// Throws fxr::Error unless text is detector or projected.
PointSource parse_point_source(const std::string& text);

// Where head poses come from: truncated normals per axis, or a bank of
// measured poses (a CSV) with jitter.
enum class PoseSource { Parametric, Bank };
PoseSource parse_pose_source(const std::string& text);  // parametric | bank

struct AxisSpec {
  double mean = 0, sigma = 0, limit = 0;  // truncated normal in [mean-limit, mean+limit]
};

struct PoseSpec {
  PoseSource source = PoseSource::Parametric;
  AxisSpec yaw{0, 18, 45}, pitch{0, 10, 30}, roll{0, 6, 20};
  std::filesystem::path bank;         // CSV yaw,pitch,roll (degrees)
  double bank_jitter_deg = 2;         // Gaussian jitter around a bank pose
};

struct ExpressionSpec {
  int max_active = 5;
  double neutral_fraction = 0.05;          // samples with no active target
  std::vector<double> count_weights{1, 1, 1, 1, 1};  // P(n active), n = 1..max_active
  double min_value = 0.05;                 // weights uniform in [min_value, 1]
  std::filesystem::path reasonable = "configs/reasonable.yaml";
  // Targets made common for the image modules: in boost_fraction of the
  // samples one of them (comma-separated names, drawn uniformly) is active
  // at a uniform weight, the others drawn around it as usual.
  std::string boost;
  double boost_fraction = 0;
  // Shapes a face moves together (a brow raise lifts the brows' inner and
  // outer parts on both sides): comma-separated sets of '+'-joined names.
  // In together_fraction of the samples one set (drawn uniformly) is active,
  // each member at the set's weight times a uniform factor in
  // [together_spread, 1], the rest drawn as usual up to max_active.
  std::string together;
  double together_fraction = 0;
  double together_spread = 0.4;
};

struct IdentitySampling {
  double sigma = 1.0;    // ICT identity modes c_i ~ N(0, sigma); 0 = the character's own face
  int every = 50;        // a new identity every this many samples
  double generic_scale = 0;    // generic variation: per-region scale jitter (fraction)
  double generic_offset = 0;   // and offset jitter (pixels of the 128 frame)
};

struct DatagenConfig {
  int count = 30000;
  uint64_t seed = 1;
  int image_size = 256;
  PointSource landmarks = PointSource::Detector;  // what /landmarks holds
  PointSource face_box = PointSource::Detector;   // projected: the crop from the projected landmarks
  int max_attempts = 8;                // draws per sample before giving up (detector misses)
  double detect_face_px = 100;         // renders are scaled so the face is this wide for detection
  int align_size = 128;
  double align_margin = 0.1;
  bool align_all_points = false;       // fit the similarity on all 68 points, not the rigid ones
  PoseSpec pose;
  ExpressionSpec expression;
  IdentitySampling identity;
  std::string crops;                   // image crops per sample (face/crops.hpp list: eyes,cheeks,nose)
  int crop_size = 48;                  // their side, pixels
  render::RenderConfig render;         // randomize.enabled defaults to true here, lights' angle_deg to 0
  std::string source_text;             // the YAML as given ("" for defaults)
  std::filesystem::path base_dir;      // relative paths in the YAML are relative to this
};

// Calls f(key, member, record) for every setting the YAML holds (its render
// section is render's own list), in file order; `key` is the YAML path,
// `record` the name of the numeric setting the dataset records (nullptr for
// those it does not: the config's text is recorded whole).
template <typename C, typename F>
void for_each_setting(C& c, F&& f) {
  f("count", c.count, nullptr);
  f("seed", c.seed, nullptr);
  f("image_size", c.image_size, nullptr);
  f("landmarks", c.landmarks, nullptr);
  f("face_box", c.face_box, nullptr);
  f("max_attempts", c.max_attempts, "max_attempts");
  f("detect_face_px", c.detect_face_px, "detect_face_px");
  f("alignment.size", c.align_size, nullptr);
  f("alignment.margin", c.align_margin, nullptr);
  f("alignment.all_points", c.align_all_points, "align_all_points");
  f("crops", c.crops, nullptr);
  f("crop_size", c.crop_size, nullptr);  // the dataset's crop_size attribute
  f("pose.source", c.pose.source, nullptr);
  f("pose.yaw.mean", c.pose.yaw.mean, nullptr);
  f("pose.yaw.sigma", c.pose.yaw.sigma, "pose_yaw_sigma");
  f("pose.yaw.limit", c.pose.yaw.limit, "pose_yaw_limit");
  f("pose.pitch.mean", c.pose.pitch.mean, nullptr);
  f("pose.pitch.sigma", c.pose.pitch.sigma, "pose_pitch_sigma");
  f("pose.pitch.limit", c.pose.pitch.limit, "pose_pitch_limit");
  f("pose.roll.mean", c.pose.roll.mean, nullptr);
  f("pose.roll.sigma", c.pose.roll.sigma, "pose_roll_sigma");
  f("pose.roll.limit", c.pose.roll.limit, "pose_roll_limit");
  f("pose.bank", c.pose.bank, nullptr);
  f("pose.bank_jitter_deg", c.pose.bank_jitter_deg, nullptr);
  f("expression.max_active", c.expression.max_active, "max_active");
  f("expression.neutral_fraction", c.expression.neutral_fraction, "neutral_fraction");
  f("expression.count_weights", c.expression.count_weights, nullptr);
  f("expression.min_value", c.expression.min_value, "min_value");
  f("expression.reasonable", c.expression.reasonable, nullptr);
  f("expression.boost", c.expression.boost, nullptr);
  f("expression.boost_fraction", c.expression.boost_fraction, "boost_fraction");
  f("expression.together", c.expression.together, nullptr);
  f("expression.together_fraction", c.expression.together_fraction, "together_fraction");
  f("expression.together_spread", c.expression.together_spread, "together_spread");
  f("identity.sigma", c.identity.sigma, "identity_sigma");
  f("identity.every", c.identity.every, "identity_every");
  f("identity.generic_scale", c.identity.generic_scale, "generic_scale");
  f("identity.generic_offset", c.identity.generic_offset, "generic_offset");
}

DatagenConfig default_datagen_config();
// Unknown keys and bad values are errors naming the file and key.
DatagenConfig load_datagen_config(const std::filesystem::path& file);
// The config text a dataset records: the YAML as given, then the command
// line's overrides (count, seed, landmarks, face_box, crops) in a section of their
// own, which parse_datagen_config applies over the YAML's own values (the
// same keys twice in one YAML document would keep the first).
std::string recorded_config_text(const DatagenConfig& c);
// The same from YAML text (as stored in a dataset); paths relative to base_dir.
DatagenConfig parse_datagen_config(const std::string& text, const std::string& name,
                                   const std::filesystem::path& base_dir);
void validate(const DatagenConfig& c);

}  // namespace fxr::datagen
