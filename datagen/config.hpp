#pragma once
// The datagen configuration (configs/datagen.yaml documents every key; the
// struct defaults are the built-in defaults). Recorded verbatim in the dataset.
#include <filesystem>
#include <string>
#include <vector>

#include "render/render_config.hpp"

namespace fxr::datagen {

// Where a sample's landmarks, or its face box, come from: dlib on the render,
// or the mesh's own projected points.
enum class PointSource { Detector, Projected };
std::string point_source_name(PointSource s);  // "detector" | "projected"
// Throws fxr::Error naming `what` unless text is detector or projected.
PointSource parse_point_source(const std::string& text, const std::string& what);

struct AxisSpec {
  double mean = 0, sigma = 0, limit = 0;  // truncated normal in [mean-limit, mean+limit]
};

struct PoseSpec {
  std::string source = "parametric";  // parametric | bank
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
  render::RenderConfig render;         // randomize.enabled defaults to true here
  std::string source_text;             // the YAML as given ("" for defaults)
  std::filesystem::path base_dir;      // relative paths in the YAML are relative to this
};

DatagenConfig default_datagen_config();
// Unknown keys and bad values are errors naming the file and key.
DatagenConfig load_datagen_config(const std::filesystem::path& file);
// The same from YAML text (as stored in a dataset); paths relative to base_dir.
DatagenConfig parse_datagen_config(const std::string& text, const std::string& name,
                                   const std::filesystem::path& base_dir);
void validate(const DatagenConfig& c);

}  // namespace fxr::datagen
