#pragma once
// What a retargeting run writes for users to import: the per-frame CSV, its
// ARKit / Live Link Face flavour, JSON, and the character as .glb with the
// animation. Frames without a face are kept and marked, never invented.
#include <string>
#include <vector>

#include "core/character.hpp"
#include "retarget/pipeline.hpp"

namespace fxr::retarget {

struct Track {
  std::vector<std::string> names;  // the model's blendshapes, in its order
  double fps = 30;
  std::vector<FrameResult> frames;
};

// frame,time_s,<names>,yaw,pitch,roll,face_found; the fields of a frame
// without a face are empty and face_found is 0.
std::string track_csv(const Track& t);

// The 52 ARKit blendshapes in the order ARKit and Live Link Face use.
const std::vector<std::string>& arkit_names();
// One frame in ARKit terms: shapes the model has by name, split Left/Right
// pairs merged into ARKit's single shape by their mean, the rest 0.
std::vector<float> to_arkit(const std::vector<std::string>& names, const std::vector<float>& weights);
// The Live Link Face CSV layout: Timecode (HH:MM:SS:FF.mmm),BlendShapeCount,
// the 52 shapes in PascalCase, HeadYaw,HeadPitch,HeadRoll (radians), and the
// six eye angles (0). A frame without a face has count 0 and empty fields.
std::string track_arkit_csv(const Track& t);

// [{"frame", "time_s", "face_found", "weights": {name: w}, "pose": [y,p,r],
//   "landmarks": [[x,y] x 68], "blink": [l,r], "iris": [[x,y]|null, ...]}]
std::string track_json(const Track& t);

// The character (identity modes left out) with the track as a glTF animation:
// morph weights (all of the character's targets) and the head's rotation
// about its pivot, one key per frame with a face.
std::string track_glb(const Track& t, const Character& c);

}  // namespace fxr::retarget
