// Inference throughput of a trained model through libtorch (the run
// directory) and OpenCV dnn (its .onnx export), one thread each, at a batch
// size: samples/s over PASSES passes of the dataset's first N landmark sets.
// onnxruntime is timed by scripts/onnxruntime_predict.js (scripts/bench.sh infer).
// Usage: fxr_infer_bench RUN_DIR MODEL.onnx DATA.h5 BATCH [N] [PASSES]
#include <opencv2/core.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "core/landmarks.hpp"
#include "core/dataset.hpp"
#include "train/onnx_export.hpp"
#include "train/trainer.hpp"

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: %s RUN_DIR MODEL.onnx DATA.h5 BATCH [N] [PASSES]\n", argv[0]);
    return 2;
  }
  try {
    const fxr::train::Model model(argv[1]);
    const fxr::train::OnnxModel onnx(argv[2]);
    const fxr::Dataset d = fxr::read_dataset(argv[3]);
    const auto batch = static_cast<size_t>(std::atoi(argv[4]));
    const size_t n = std::min(d.count, argc > 5 ? static_cast<size_t>(std::atoi(argv[5])) : size_t{2048});
    const int passes = argc > 6 ? std::atoi(argv[6]) : 3;
    fxr::train::set_torch_threads(1);
    cv::setNumThreads(1);
    auto time = [&](auto&& run) {
      run();  // warm-up
      const auto t0 = std::chrono::steady_clock::now();
      for (int p = 0; p < passes; ++p) run();
      return static_cast<double>(n) * passes /
             std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    };
    const double torch = time([&] {
      for (size_t b = 0; b < n; b += batch) model.predict(&d.landmarks[b * fxr::kLandmarkFloats], std::min(batch, n - b));
    });
    const double opencv = time([&] { onnx.predict(d.landmarks.data(), n, batch); });
    std::printf("batch %zu: libtorch %.0f samples/s, OpenCV dnn %.0f samples/s\n", batch, torch, opencv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fxr_infer_bench: %s\n", e.what());
    return 1;
  }
  return 0;
}
