#include "retarget/passes.hpp"

#include <chrono>
#include <optional>

#include "core/error.hpp"
#include "core/image.hpp"
#include "core/progress.hpp"
#include "retarget/evaluate.hpp"
#include "train/trainer.hpp"

namespace fxr::retarget {

double sequence_fps(const FrameSource& frames, const SequenceInput& in) {
  return frames.fps() > 0 ? frames.fps() : (in.fps > 0 ? in.fps : 30.0);
}

Track track_sequence(const SequenceInput& in, const train::Model& model, const Character& character,
                     const RetargetOptions& o, const face::LandmarkPredictor& predictor, const std::string& what,
                     const FrameFn& each, const TrackCheck& check) {
  Track t;
  t.names = model.blendshape_names();
  // A live input is opened once the pipeline is ready, so no frame arrives
  // (and is dropped) while it loads; its rate is --fps or 30.
  const bool live = is_live_input(in.path);
  std::optional<Retargeter> pipeline;
  if (live) {
    t.fps = in.fps > 0 ? in.fps : 30.0;
    pipeline.emplace(model, character, o, t.fps, predictor);
  }
  FrameSource frames(in.path, in.stop);
  if (!live) {
    t.fps = sequence_fps(frames, in);
    pipeline.emplace(model, character, o, t.fps, predictor);
  }
  const long total = frames.frame_count();
  Progress progress(what, total > 0 ? static_cast<size_t>(total) : 0);
  std::chrono::steady_clock::time_point first;
  while (auto img = frames.next()) {
    t.frames.push_back(pipeline->process(*img));
    each(*img, t.frames.back(), t.frames.size() - 1);
    if (frames.live()) {
      const auto arrived = frames.arrival();
      if (t.live.empty()) first = arrived;
      using ms = std::chrono::duration<double, std::milli>;
      t.live.push_back({frames.index(), ms(arrived - first).count() / 1000.0,
                        ms(std::chrono::steady_clock::now() - arrived).count()});
    }
    progress.advance();
  }
  t.dropped = frames.dropped();
  if (t.frames.empty()) throw Error(in.path + ": no frames");
  if (frames_with_face(t) == 0) {
    throw Error(in.path + ": no face found in any of " + std::to_string(t.frames.size()) + " frames");
  }
  if (check) check(t);
  progress.finish();
  return t;
}

ActorCalibration calibrate_on_sequence(const SequenceInput& in, const train::Model& model, const Character& character,
                                       const RetargetOptions& o, const face::LandmarkPredictor& predictor, bool pose) {
  std::optional<ActorCalibration> cal;
  track_sequence(
      in, model, character, o, predictor, "calibrate", [](const Image&, const FrameResult&, size_t) {},
      [&](const Track& t) {
        cal = calibrate_actor(t, character, model.alignment(), predictor, pose);
        if (!cal) {
          throw Error(in.path + ": --calibrate needs 10 rest frames (lips closed, brows and mouth at their " +
                      "median); this input has " + std::to_string(summarise(t).rest_frames));
        }
      });
  return *cal;
}

PhotoPass track_photos(const std::vector<std::filesystem::path>& files, const std::filesystem::path& root,
                       const std::string& what, const train::Model& model, const Character& character,
                       RetargetOptions o, const face::LandmarkPredictor& predictor, bool all_faces,
                       const PhotoFn& each) {
  o.photos = true;
  PhotoPass out;
  Track& t = out.track;
  t.names = model.blendshape_names();
  t.all_faces = all_faces;
  Retargeter pipeline(model, character, o, t.fps, predictor);
  Progress progress("photos", files.size());
  for (const std::filesystem::path& f : files) {
    const std::string name = f.lexically_relative(root).generic_string();
    std::vector<FrameResult> found;
    std::optional<Image> img;
    try {
      img = read_image(f);
    } catch (const Error& e) {
      out.unreadable.push_back(std::string(e.what()) + "; its row has face_found 0");
    }
    if (img) {
      found = pipeline.process_photo(*img, all_faces);
      if (each) each(*img, found, name);
    }
    if (found.empty()) {
      t.frames.emplace_back();
      t.photos.push_back({name, -1});
    }
    for (size_t k = 0; k < found.size(); ++k) {
      t.frames.push_back(std::move(found[k]));
      t.photos.push_back({name, all_faces ? static_cast<int>(k) : -1});
    }
    out.faces += found.size();
    out.with_face += found.empty() ? 0 : 1;
    progress.advance();
  }
  if (out.faces == 0) throw Error(what + ": no face found in any of " + std::to_string(files.size()) + " images");
  progress.finish();
  return out;
}

}  // namespace fxr::retarget
