#pragma once
// `fxr view`: a folder with one index.html that plays a video beside the
// character animated by its glb (three.js), the weight curves below with a
// cursor, and the most active shapes at the current frame. It opens from
// file:// offline: three.js comes bundled (data/viewer/viewer.js, from npm
// by scripts/fetch_viewer.sh) and the animation is a script (data.js).
#include <filesystem>
#include <string>

namespace fxr::view {

struct ViewInput {
  std::string csv;              // fxr retarget's CSV of a sequence (frame,time_s,<names>,yaw,pitch,roll,face_found)
  std::string csv_name;         // for errors
  std::string glb;              // the character with its animation (fxr retarget --glb)
  std::filesystem::path video;  // copied beside the page; empty: the page steps through the frames alone
  std::string title;
};

// Writes out/ (made if missing): viewer.js, data.js, the video, then
// index.html, each atomically (a folder without index.html is unfinished).
// Throws fxr::Error naming the problem: a CSV not of a sequence from fxr
// retarget, no viewer bundle (run scripts/fetch_viewer.sh), an unwritable out.
void write_view(const std::filesystem::path& out, const ViewInput& in);

}  // namespace fxr::view
