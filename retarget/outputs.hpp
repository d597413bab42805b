#pragma once
// What a retargeting run writes for users to import: the per-frame CSV, its
// ARKit / Live Link Face flavour, JSON, and the character as .glb with the
// animation. Frames without a face are kept and marked, never invented.
#include <string>
#include <vector>

#include "core/character.hpp"
#include "retarget/pipeline.hpp"

namespace fxr::retarget {

// Which photo (and which face in it) a row of a photo track is.
struct PhotoRow {
  std::string file;  // relative to the input folder
  int face = -1;     // 0 = most confident; -1: no face (or only one face a photo is read)
};

// Requires (of every writer below): a found frame's weights in `names` order,
// one per name; `photos` empty or one per frame. Frame i's time is i / fps.
// A live frame's stamp: frames are dropped while one is processed, so rows
// carry their number in the stream and their time.
struct LiveStamp {
  size_t frame = 0;        // the frame's number in the stream
  double time_s = 0;       // its arrival, after the first frame's
  double latency_ms = 0;   // from its arrival to its result sent (the VMC bundle, with --vmc)
};

struct Track {
  std::vector<std::string> names;  // the model's blendshapes, in its order
  double fps = 30;
  std::vector<FrameResult> frames;
  std::vector<LiveStamp> live;   // one per frame for a live input; empty: frame i at i / fps
  size_t dropped = 0;            // live frames dropped (not processed)
  std::vector<PhotoRow> photos;  // one per frame for independent photos; empty for a sequence
  bool all_faces = false;        // photos: every face a row (face and box columns)
};

// How many of the track's frames found a face.
size_t frames_with_face(const Track& t);

// frame,time_s,<names>,yaw,pitch,roll,face_found; the fields of a frame
// without a face are empty and face_found is 0. A photo track starts its rows
// with file (and with every face read: face,box_left,box_top,box_right,box_bottom)
// instead of frame,time_s.
std::string track_csv(const Track& t);

// The 52 ARKit blendshapes in the order ARKit and Live Link Face use.
const std::vector<std::string>& arkit_names();
// The same names in PascalCase (EyeBlinkLeft): Live Link Face's CSV header and
// the VMC protocol's blend names.
const std::vector<std::string>& arkit_pascal_names();
// One frame in ARKit terms: shapes the model has by name, split Left/Right
// pairs merged into ARKit's single shape by their mean, the rest 0.
// Requires: weights.size() == names.size(). Ensures: 52 values in arkit_names() order.
std::vector<float> to_arkit(const std::vector<std::string>& names, const std::vector<float>& weights);
// The Live Link Face CSV layout: Timecode (HH:MM:SS:FF.mmm),BlendShapeCount,
// the 52 shapes in PascalCase, HeadYaw,HeadPitch,HeadRoll (radians), and the
// six eye angles (0). A frame without a face has count 0 and empty fields.
// The head angles are `pose` (not camera_pose); frames are numbered within each
// second at round(fps).
std::string track_arkit_csv(const Track& t);

// [{"frame", "time_s", "face_found", "weights": {name: w}, "pose": [y,p,r],
//   "camera_pose": [y,p,r] (differs from pose after --calibrate's straight ahead),
//   "landmarks": [[x,y] x 68], "blink": [l,r], "iris": [[x,y]|null, ...],
//   "gaze_offset": [[h,v]|null, ...]}]; photos: "file" (and "face", "box")
//   instead of "frame" and "time_s".
std::string track_json(const Track& t);

// The character (identity modes left out) with the track as a glTF animation:
// morph weights (all of the character's targets) and the head's rotation
// about its pivot, one key per frame with a face. Targets of `c` the track
// lacks (matched by name) stay at 0.
std::string track_glb(const Track& t, const Character& c);

}  // namespace fxr::retarget
