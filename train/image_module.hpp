#pragma once
// The image modules (the paper's complementary modules, trained here on
// synthetic crops instead of labelled footage): small CNNs that read a weight
// the 68 landmarks barely move from a grey crop of the face (face/crops.hpp).
//   puff:  each cheek's crop -> that side's cheekPuff (one network, the left
//          cheek cut mirrored)
//   sneer: the nose crop -> noseSneerLeft, noseSneerRight
//   lip:   the nose crop -> mouthUpperUpLeft, mouthUpperUpRight
//   eyes:  each eye's crop -> that eye's blink and looks in / out / up /
//          down (one network, the left eye cut mirrored)
// A module file is <model>/module_<name>.onnx: input `crop` float32
// [N,1,S,S] (face::standardise_crop of the crop's bytes), output `weights`
// [N,T] in (0,1); metadata names the module, its crops and their size, its
// targets, and the character and dataset it was trained on (the test
// figures are in module_<name>.json). A module of several members (the same
// network trained from different seeds on the same split) outputs their
// mean: one small network's readings move by seed more than by recipe
// (docs/modules.md).
// No torch in this header.
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "face/crops.hpp"

namespace fxr::train {

struct ModuleSpec {
  std::string name;                  // puff | sneer | lip | eyes
  std::string crop_list;             // what datagen --crops needs for it
  std::vector<face::CropKind> crops; // each read by the one network
  // Per crop, the targets of the network's outputs (T each).
  std::vector<std::vector<std::string>> targets;
  // A crop mirrored is a face whose output t is output mirror[t] (empty: the
  // crop has no mirror image of its own kind). Training flips half its
  // crops; reading averages a crop's and its mirror's.
  std::vector<int> mirror;
  // Read in photos too. A photo has no rest frames whose reading could come
  // off: a module that takes identity for its target (the lip module: a
  // moustache for a raised lip) is read in videos only.
  bool photos = true;
  size_t outputs() const { return targets[0].size(); }
};

// The modules fxr knows, in --module order.
const std::vector<ModuleSpec>& module_specs();
// Throws fxr::Error naming the text and the modules for an unknown name.
const ModuleSpec& module_spec(const std::string& name);
std::filesystem::path module_file(const std::filesystem::path& model_dir, const std::string& name);

struct ModuleTrainOptions {
  std::filesystem::path data, model_dir;  // crops dataset (datagen --crops); the model folder it joins
  std::string module;
  int epochs = 20, batch = 64, width = 16;  // width: the first conv's channels (then x2, x4, x4)
  int members = 3;                          // networks averaged (member k > 0: its own init, shuffle, augmentation),
                                            // trained side by side, one a core
  double lr = 2e-3;
  uint64_t seed = 1;                        // the split's, and member 0's
  bool quiet = false;
};

struct ModuleReport {
  std::vector<double> train_loss, val_loss;  // per epoch, the members' mean
  std::vector<int> best_epochs;              // per member
  int64_t parameters = 0;
  size_t train_samples = 0, test_samples = 0;
  std::vector<double> test_r2;  // per target (crop-major), through the exported file (OpenCV dnn), mirror averaged
  std::vector<std::vector<double>> member_test_r2;  // the same, each member alone (none for a single network)
  double seconds = 0;
};

// Trains on the dataset's crops of the module's kind (identity-disjoint
// train / val / test split, train.yaml's fractions) and writes
// module_<name>.onnx (checked, atomically), module_<name>.json (the report)
// and module_<name>.png (loss curves) into model_dir. Throws fxr::Error when
// the dataset has no such crops, lacks a target, is too small to split, or
// model_dir has no model.json.
ModuleReport train_module(const ModuleTrainOptions& o);

// One module file, read by OpenCV dnn.
class ImageModule {
 public:
  // Throws fxr::Error naming the file when it is missing (with `flag`, the
  // option that turns the module off), not an fxr module, of another module,
  // or made for another character than `character` (a character record;
  // "" skips the check).
  ImageModule(const std::filesystem::path& file, const std::string& name, const std::string& character,
              const std::string& flag);
  // The same checks on a module file's bytes (the trainer reads each member
  // alone without writing it).
  static ImageModule from_bytes(const std::string& bytes, const std::string& name, const std::string& character);
  ~ImageModule();
  ImageModule(ImageModule&&) noexcept;
  const ModuleSpec& spec() const;
  int crop_size() const;
  // The network's outputs for crops (n x S x S bytes; n x outputs()), each
  // the mean of its reading and its mirror's where the spec has a mirror.
  // Not thread-safe (OpenCV's net keeps state).
  std::vector<float> read(const uint8_t* crops, size_t n) const;
  // The raw network on standardised crops [n,1,S,S] (no mirror).
  std::vector<float> forward(const float* x, size_t n) const;

 private:
  // `label` names the bytes in errors (the file's path).
  ImageModule(const std::string& bytes, const std::string& label, const std::string& name, const std::string& character,
              const std::string& flag);
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Writes a module's ONNX graph from each member's trained arrays, in network
// order (conv w, b for each of the four convs, then fc1 w, b and fc2 w, b;
// torch's layouts); the output is the members' mean. Internal to train/ (the
// trainer and its tests).
std::string module_onnx_bytes(const ModuleSpec& spec, int crop_size, int width,
                              const std::vector<std::vector<std::vector<float>>>& members,
                              const std::vector<std::pair<std::string, std::string>>& metadata);

}  // namespace fxr::train
