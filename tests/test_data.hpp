#pragma once
// Small real datasets for the training and ONNX tests: projected landmarks
// (no detector, fast) of the fixture character.
#include <filesystem>
#include <string>

#include "datagen/generator.hpp"
#include "test_util.hpp"

namespace fxr::test {

// Generates tmp_dir()/NAME.h5 with `count` samples (seed 5, a new identity
// every 20 samples, 128 px renders) and returns its path.
inline std::filesystem::path small_dataset(const std::string& name, int count) {
  const std::filesystem::path out = tmp_dir() / (name + ".h5");
  datagen::DatagenConfig c = datagen::default_datagen_config();
  c.count = count;
  c.seed = 5;
  c.image_size = 128;
  c.render.width = c.render.height = 128;
  c.identity.every = 20;
  c.landmarks = c.face_box = datagen::PointSource::Projected;
  c.expression.reasonable = std::filesystem::path(FXR_CONFIGS_DIR) / "reasonable.yaml";
  datagen::Generator g(ict(), kCharacterFile, c);
  datagen::RunOptions o;
  o.out = out;
  o.quiet = true;
  g.run(o);
  return out;
}

}  // namespace fxr::test
