#pragma once
// ONNX export of a trained model (libonnx's protobuf classes; libtorch has no
// C++ exporter) and inference of such files through OpenCV's dnn module.
// Graph: input `landmarks` float32 [N,68,2] (aligned, the model's template
// frame), output `weights` float32 [N,K]. Built from ops that both
// onnxruntime and OpenCV 4.6 dnn run: per-region, per-group and per-head
// matmuls are grouped Convs, index gathers are 0/1 selection MatMuls.
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "train/trainer.hpp"

namespace fxr::train {

struct ExportOptions {
  int opset = 13;
  // Append the Reasonable-Array zeroing (the smaller weight of every active
  // forbidden pair, pairs in datagen::ReasonableArray::apply's order).
  // Requires: pairs of target indices in [0, K) (not checked).
  bool with_postprocess = false;
  std::vector<std::pair<int, int>> forbidden_pairs;
};

inline constexpr int kMinOpset = 11;

// Writes the .onnx atomically after onnx::checker and strict shape inference
// passed; throws fxr::Error (nothing written) otherwise, and for an opset outside
// [kMinOpset, 17] or an unwritable `out`.
void export_onnx(const Model& model, const std::filesystem::path& out, const ExportOptions& opts);

// Runs onnx::checker::check_model and strict shape inference on a serialised
// model; throws fxr::Error with the checker's message. (Also a test hook.)
void check_onnx(const std::string& bytes, const std::string& what);

// An exported model run by OpenCV dnn.
class OnnxModel {
 public:
  // Throws fxr::Error when the file is unreadable, not ONNX, lacks fxr's
  // blendshape_names metadata, or OpenCV dnn cannot load it. Silences OpenCV's
  // log process-wide.
  explicit OnnxModel(const std::filesystem::path& file);
  ~OnnxModel();
  OnnxModel(OnnxModel&&) noexcept;
  // aligned: n x 68 x 2 -> n x K, in batches of `batch` (throws fxr::Error for 0).
  // Not thread-safe despite const (OpenCV's net keeps state): one per thread.
  // Unlike Model::predict, non-finite input is not checked.
  std::vector<float> predict(const float* aligned, size_t n, size_t batch = 1024) const;
  const std::vector<std::string>& blendshape_names() const;
  // A metadata_props value ("" when absent).
  std::string metadata(const std::string& key) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fxr::train
