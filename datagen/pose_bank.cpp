#include "datagen/pose_bank.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/progress.hpp"
#include "core/video.hpp"
#include "face/detector.hpp"
#include "face/head_pose.hpp"

namespace fxr::datagen {

std::vector<render::Pose> read_pose_bank(const std::filesystem::path& csv) {
  std::istringstream in(read_file(csv));
  std::vector<render::Pose> out;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    double v[3];
    const char* p = line.data();
    const char* end = p + line.size();
    bool ok = true;
    for (int i = 0; i < 3 && ok; ++i) {
      while (p < end && *p == ' ') ++p;
      const auto [q, ec] = std::from_chars(p, end, v[i]);
      ok = ec == std::errc() && std::abs(v[i]) <= 90;
      p = q;
      while (p < end && *p == ' ') ++p;
      if (i < 2) ok = ok && p < end && *p++ == ',';
    }
    ok = ok && p == end;  // three numbers, nothing after them
    if (!ok) {
      if (n == 1 && out.empty()) continue;  // a header
      throw Error(csv.string() + ":" + std::to_string(n) + ": expected yaw,pitch,roll in degrees");
    }
    out.push_back({v[0], v[1], v[2]});
  }
  if (out.empty()) throw Error(csv.string() + ": no poses");
  return out;
}

PoseEstimates estimate_poses(const std::string& input, const Character& c, double focal) {
  FrameSource frames(input);
  const face::FaceDetector detector;
  const face::LandmarkPredictor predictor;
  const face::Model68 model = face::detector_landmarks(c, detector, predictor);
  const long total = frames.frame_count();
  Progress progress("poses", total > 0 ? static_cast<size_t>(total) : 0);
  PoseEstimates out;
  while (auto img = frames.next()) {
    ++out.frames;
    progress.advance();
    const auto box = detector.detect(*img, img->width > 800 ? 0.5 : 1.0);
    if (!box) continue;
    const face::Points68 pts = predictor.predict(*img, *box);
    const double f = focal > 0 ? focal : img->width;
    const auto pose = face::estimate_pose(pts, model, {f, 0.5 * img->width - 0.5, 0.5 * img->height - 0.5});
    if (!pose || std::abs(pose->yaw_deg) > 90 || std::abs(pose->pitch_deg) > 90 || std::abs(pose->roll_deg) > 90) continue;
    out.poses.push_back(*pose);
  }
  if (out.poses.empty()) throw Error(input + ": no face found in any of " + std::to_string(out.frames) + " frames");
  progress.finish();
  return out;
}

std::string pose_bank_csv(const std::vector<render::Pose>& poses) {
  std::string csv = "yaw,pitch,roll\n";
  for (const render::Pose& p : poses) {
    char line[96];
    std::snprintf(line, sizeof line, "%.2f,%.2f,%.2f\n", p.yaw_deg, p.pitch_deg, p.roll_deg);
    csv += line;
  }
  return csv;
}

}  // namespace fxr::datagen
