#include "retarget/outputs.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <numbers>

#include "core/gltf_io.hpp"
#include "render/camera.hpp"

namespace fxr::retarget {
namespace {

// Fixed decimals (the CSV stays diff-able and deterministic).
void append_number(std::string& s, double v, int decimals = 4) {
  char buf[48];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  s += buf;
}

double time_of(const Track& t, size_t i) { return t.live.empty() ? static_cast<double>(i) / t.fps : t.live[i].time_s; }
size_t frame_of(const Track& t, size_t i) { return t.live.empty() ? i : t.live[i].frame; }

}  // namespace

// A file name as one CSV field: quoted when it holds a comma, quote or newline.
std::string csv_field(const std::string& v) {
  if (v.find_first_of(",\"\n\r") == std::string::npos) return v;
  std::string q = "\"";
  for (char c : v) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

size_t frames_with_face(const Track& t) {
  return static_cast<size_t>(std::count_if(t.frames.begin(), t.frames.end(), [](const FrameResult& f) { return f.found; }));
}

std::string track_csv(const Track& t) {
  const bool photos = !t.photos.empty(), faces = t.all_faces;
  std::string s = photos ? (faces ? "file,face,box_left,box_top,box_right,box_bottom" : "file") : "frame,time_s";
  for (const auto& n : t.names) s.append(",").append(n);
  s += ",yaw,pitch,roll,face_found\n";
  for (size_t i = 0; i < t.frames.size(); ++i) {
    const FrameResult& f = t.frames[i];
    if (photos) {
      s += csv_field(t.photos[i].file);
      if (faces) {
        s += ',';
        if (t.photos[i].face >= 0) s += std::to_string(t.photos[i].face);
        for (float v : {f.box.left, f.box.top, f.box.right, f.box.bottom}) {
          s += ',';
          if (f.found) append_number(s, v, 1);
        }
      }
    } else {
      s += std::to_string(frame_of(t, i));
      s += ',';
      append_number(s, time_of(t, i), 5);
    }
    if (!f.found) {
      s.append(t.names.size() + 3, ',');
      s += ",0\n";
      continue;
    }
    for (float w : f.weights) {
      s += ',';
      append_number(s, w);
    }
    for (double a : {f.pose.yaw_deg, f.pose.pitch_deg, f.pose.roll_deg}) {
      s += ',';
      append_number(s, a, 2);
    }
    s += ",1\n";
  }
  return s;
}

const std::vector<std::string>& arkit_names() {
  static const std::vector<std::string> names = {
      "eyeBlinkLeft",     "eyeLookDownLeft",  "eyeLookInLeft",      "eyeLookOutLeft",      "eyeLookUpLeft",
      "eyeSquintLeft",    "eyeWideLeft",      "eyeBlinkRight",      "eyeLookDownRight",    "eyeLookInRight",
      "eyeLookOutRight",  "eyeLookUpRight",   "eyeSquintRight",     "eyeWideRight",        "jawForward",
      "jawLeft",          "jawRight",         "jawOpen",            "mouthClose",          "mouthFunnel",
      "mouthPucker",      "mouthLeft",        "mouthRight",         "mouthSmileLeft",      "mouthSmileRight",
      "mouthFrownLeft",   "mouthFrownRight",  "mouthDimpleLeft",    "mouthDimpleRight",    "mouthStretchLeft",
      "mouthStretchRight", "mouthRollLower",  "mouthRollUpper",     "mouthShrugLower",     "mouthShrugUpper",
      "mouthPressLeft",   "mouthPressRight",  "mouthLowerDownLeft", "mouthLowerDownRight", "mouthUpperUpLeft",
      "mouthUpperUpRight", "browDownLeft",    "browDownRight",      "browInnerUp",         "browOuterUpLeft",
      "browOuterUpRight", "cheekPuff",        "cheekSquintLeft",    "cheekSquintRight",    "noseSneerLeft",
      "noseSneerRight",   "tongueOut"};
  return names;
}

std::vector<float> to_arkit(const std::vector<std::string>& names, const std::vector<float>& w) {
  const auto& arkit = arkit_names();
  std::vector<float> out(arkit.size(), 0.0f);
  for (size_t i = 0; i < arkit.size(); ++i) {
    if (const auto k = index_of(names, arkit[i])) {
      out[i] = w[*k];
      continue;
    }
    const auto l = index_of(names, arkit[i] + "Left"), r = index_of(names, arkit[i] + "Right");
    if (l && r) out[i] = 0.5f * (w[*l] + w[*r]);
  }
  return out;
}

const std::vector<std::string>& arkit_pascal_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v = arkit_names();
    for (std::string& n : v) n[0] = static_cast<char>(std::toupper(static_cast<unsigned char>(n[0])));
    return v;
  }();
  return names;
}

std::string track_arkit_csv(const Track& t) {
  std::string s = "Timecode,BlendShapeCount";
  for (const auto& n : arkit_pascal_names()) s.append(",").append(n);
  const char* extra[] = {"HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch",
                         "LeftEyeRoll", "RightEyeYaw", "RightEyePitch", "RightEyeRoll"};
  for (const char* e : extra) s.append(",").append(e);
  s += '\n';
  const long rate = std::max(1L, std::lround(t.fps));
  for (size_t i = 0; i < t.frames.size(); ++i) {
    const FrameResult& f = t.frames[i];
    long frame = static_cast<long>(i) % rate, secs = static_cast<long>(i) / rate;
    if (!t.live.empty()) {  // live frames at their arrival
      secs = static_cast<long>(std::floor(t.live[i].time_s));
      frame = std::min(rate - 1, static_cast<long>((t.live[i].time_s - static_cast<double>(secs)) * static_cast<double>(rate)));
    }
    char tc[96];
    std::snprintf(tc, sizeof tc, "%02ld:%02ld:%02ld:%02ld.000", secs / 3600, (secs / 60) % 60, secs % 60, frame);
    s += tc;
    if (!f.found) {
      s += ",0";
      s.append(arkit_names().size() + 9, ',');
      s += '\n';
      continue;
    }
    s += ",61";
    for (float w : to_arkit(t.names, f.weights)) {
      s += ',';
      append_number(s, w);
    }
    constexpr double kRad = std::numbers::pi / 180.0;
    for (double a : {f.pose.yaw_deg, f.pose.pitch_deg, f.pose.roll_deg}) {
      s += ',';
      append_number(s, a * kRad);
    }
    s += ",0,0,0,0,0,0\n";
  }
  return s;
}

std::string track_json(const Track& t) {
  nlohmann::json frames = nlohmann::json::array();
  for (size_t i = 0; i < t.frames.size(); ++i) {
    const FrameResult& f = t.frames[i];
    nlohmann::json j = {{"frame", frame_of(t, i)}, {"time_s", time_of(t, i)}, {"face_found", f.found}};
    if (!t.live.empty()) j["latency_ms"] = t.live[i].latency_ms;
    if (!t.photos.empty()) {
      j = {{"file", t.photos[i].file}, {"face_found", f.found}};
      if (t.photos[i].face >= 0) j["face"] = t.photos[i].face;
      if (f.found) j["box"] = {f.box.left, f.box.top, f.box.right, f.box.bottom};
    }
    if (f.found) {
      nlohmann::json w = nlohmann::json::object();
      for (size_t k = 0; k < t.names.size(); ++k) w[t.names[k]] = f.weights[k];
      j["weights"] = std::move(w);
      j["pose"] = {f.pose.yaw_deg, f.pose.pitch_deg, f.pose.roll_deg};
      j["camera_pose"] = {f.camera_pose.yaw_deg, f.camera_pose.pitch_deg, f.camera_pose.roll_deg};
      nlohmann::json lm = nlohmann::json::array();
      for (const auto& p : f.landmarks) lm.push_back({p.x(), p.y()});
      j["landmarks"] = std::move(lm);
      j["blink"] = {f.blink[kLeft], f.blink[kRight]};
      nlohmann::json iris = nlohmann::json::array();
      for (const auto& c : f.iris) iris.push_back(c ? nlohmann::json{c->x(), c->y()} : nlohmann::json());
      j["iris"] = std::move(iris);
      // The gaze module's input: iris offset less the head's parallax (eyes.hpp).
      nlohmann::json gaze = nlohmann::json::array();
      for (size_t s = 0; s < 2; ++s) {
        gaze.push_back(f.iris[s] ? nlohmann::json{f.gaze[s].horizontal, f.gaze[s].vertical} : nlohmann::json());
      }
      j["gaze_offset"] = std::move(gaze);
    }
    frames.push_back(std::move(j));
  }
  return frames.dump(1) + "\n";
}

std::string track_glb(const Track& t, const Character& c) {
  Character out = c;
  out.identity_modes.clear();  // 30 MB nobody animating the face needs
  const DriveMap map = drive_map(c, t.names);
  CharacterAnimation a;
  for (size_t i = 0; i < t.frames.size(); ++i) {
    const FrameResult& f = t.frames[i];
    if (!f.found) continue;
    a.times.push_back(static_cast<float>(time_of(t, i)));
    const size_t at = a.weights.size();
    a.weights.resize(at + c.targets.size(), 0.0f);
    for (const auto& [k, w] : drive(map, f.weights.data())) a.weights[at + k] = w;
    const Eigen::Quaternionf q(render::pose_rotation(f.pose).cast<float>());
    Eigen::Vector4f v(q.x(), q.y(), q.z(), q.w());
    // q and -q are one rotation: keep neighbours on one side, or interpolation spins the long way.
    if (!a.rotations.empty() && a.rotations.back().dot(v) < 0) v = -v;
    a.rotations.push_back(v);
  }
  return character_to_glb(out, &a);
}

}  // namespace fxr::retarget
