#include "train/image_module.hpp"

#include <onnx/onnx_pb.h>

#include <algorithm>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/dnn.hpp>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "train/onnx_export.hpp"
#include "train/onnx_graph.hpp"

namespace fxr::train {

namespace fs = std::filesystem;

const std::vector<ModuleSpec>& module_specs() {
  static const std::vector<ModuleSpec> specs{
      {"puff", "cheeks", {face::CropKind::CheekRight, face::CropKind::CheekLeft}, {{"cheekPuffRight"}, {"cheekPuffLeft"}}, {}},
      {"sneer", "nose", {face::CropKind::Nose}, {{"noseSneerLeft", "noseSneerRight"}}, {1, 0}},
      // The same crop's upper lip: a raised lip bares the upper teeth, which
      // the lip's few landmarks barely tell from a shrug or a funnel. Not in
      // photos: a moustache reads as a raised lip (walter2_crop.jpg 0.75).
      {"lip", "nose", {face::CropKind::Nose}, {{"mouthUpperUpLeft", "mouthUpperUpRight"}}, {1, 0}, false},
      // The left eye's crop is cut mirrored: a right eye whose "in" is
      // towards the nose as well, read by the same network. Squint and wide
      // are left to the landmarks: on the crops they read R2 0.1-0.4.
      {"eyes",
       "eyes",
       {face::CropKind::EyeRight, face::CropKind::EyeLeft},
       {{"eyeBlinkRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight", "eyeLookDownRight"},
        {"eyeBlinkLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft", "eyeLookDownLeft"}},
       {}},
  };
  return specs;
}

const ModuleSpec& module_spec(const std::string& name) {
  for (const auto& s : module_specs()) {
    if (s.name == name) return s;
  }
  std::string known;
  for (const auto& s : module_specs()) known += (known.empty() ? "" : ", ") + s.name;
  throw Error("module '" + name + "': not one of " + known);
}

namespace {

std::string crops_text(const ModuleSpec& s) {
  std::string out;
  for (face::CropKind k : s.crops) {
    if (!out.empty()) out += ',';
    out += face::crop_name(k);
  }
  return out;
}

}  // namespace

fs::path module_file(const fs::path& model_dir, const std::string& name) { return model_dir / ("module_" + name + ".onnx"); }

std::string module_onnx_bytes(const ModuleSpec& spec, int crop_size, int width,
                              const std::vector<std::vector<std::vector<float>>>& members,
                              const std::vector<std::pair<std::string, std::string>>& metadata) {
  if (members.empty()) throw Error("module export: no members");
  onnx::ModelProto m;
  onnx::GraphProto* gp = start_model(m, 13, "fxr_module_" + spec.name);
  Graph g(gp);
  const auto t = static_cast<int64_t>(spec.outputs());
  tensor_io(gp->add_input(), "crop", {1, crop_size, crop_size});
  tensor_io(gp->add_output(), "weights", {t});
  const int64_t w = width;
  const int64_t channels[5] = {1, w, 2 * w, 4 * w, 4 * w};
  // Each member is its own chain from the crop; a single member's graph
  // (and names) is what it was before there were members.
  const size_t k_members = members.size();
  std::vector<std::string> outputs;
  for (size_t k = 0; k < k_members; ++k) {
    const auto& a = members[k];
    if (a.size() != 12) throw Error("module export: 12 arrays expected");
    std::string pre;  // built in steps: GCC 12 warns (falsely, -Wrestrict) on "m" + to_string + "_"
    if (k > 0) pre.append("m").append(std::to_string(k + 1)).append("_");
    std::string x = "crop";
    int64_t side = crop_size;
    for (int l = 0; l < 4; ++l) {
      const std::string id = std::to_string(l + 1);
      const auto& wt = a[size_t(2 * l)];
      if (wt.size() != size_t(channels[l + 1] * channels[l] * 9)) throw Error("module export: conv" + id + " size");
      onnx::NodeProto* n = g.op("Conv", {x, g.constant(pre + "conv" + id + "_w", {channels[l + 1], channels[l], 3, 3}, wt),
                                         g.constant(pre + "conv" + id + "_b", {channels[l + 1]}, a[size_t(2 * l + 1)])});
      Graph::attr(n, "kernel_shape", std::vector<int64_t>{3, 3});
      Graph::attr(n, "strides", std::vector<int64_t>{2, 2});
      Graph::attr(n, "pads", std::vector<int64_t>{1, 1, 1, 1});
      x = g.leaky(n->output(0));
      side = (side - 1) / 2 + 1;
    }
    onnx::NodeProto* flat = g.op("Flatten", {x});
    Graph::attr(flat, "axis", int64_t{1});
    const int64_t features = channels[4] * side * side, hidden = static_cast<int64_t>(a[9].size());
    if (a[8].size() != size_t(hidden * features) || a[10].size() != size_t(t * hidden) || a[11].size() != size_t(t)) {
      throw Error("module export: fully connected sizes");
    }
    x = g.leaky(g.gemm(flat->output(0), g.constant(pre + "fc1_w", {hidden, features}, a[8]),
                       g.constant(pre + "fc1_b", {hidden}, a[9])));
    x = g.gemm(x, g.constant(pre + "fc2_w", {t, hidden}, a[10]), g.constant(pre + "fc2_b", {t}, a[11]));
    outputs.push_back(k_members == 1 ? g.apply("Sigmoid", {x}, "weights") : g.apply("Sigmoid", {x}));
  }
  if (k_members > 1) {  // the members' mean
    std::string sum = outputs[0];
    for (size_t k = 1; k < k_members; ++k) sum = g.apply("Add", {sum, outputs[k]});
    g.apply("Mul", {sum, g.constant("member_mean", {1}, {1.0f / static_cast<float>(k_members)})}, "weights");
  }
  auto meta = [&](const std::string& key, const std::string& value) { add_meta(m, key, value); };
  meta("fxr_module", spec.name);
  meta("crops", crops_text(spec));
  meta("crop_size", std::to_string(crop_size));
  if (k_members > 1) meta("members", std::to_string(k_members));
  meta("targets", nlohmann::json(spec.targets).dump());
  meta("input", "crop [N,1,S,S]: the crop's grey bytes less their mean over their standard deviation "
                "(face::standardise_crop)");
  for (const auto& [k, v] : metadata) meta(k, v);
  std::string bytes;
  if (!m.SerializeToString(&bytes)) throw Error("module export: cannot serialise the model");
  check_onnx(bytes, "module " + spec.name);
  return bytes;
}

struct ImageModule::Impl {
  ModuleSpec spec;
  int size = 0;
  mutable cv::dnn::Net net;
};

namespace {

std::string module_bytes(const fs::path& file, const std::string& name, const std::string& flag) {
  if (!fs::exists(file)) {
    throw Error(file.string() + ": no " + name + " module (train it: fxr train-module --module " + name + "; or pass " +
                flag + ")");
  }
  return read_file(file);
}

}  // namespace

ImageModule::ImageModule(const fs::path& file, const std::string& name, const std::string& character,
                         const std::string& flag)
    : ImageModule(module_bytes(file, name, flag), file.string(), name, character, flag) {}

ImageModule ImageModule::from_bytes(const std::string& bytes, const std::string& name, const std::string& character) {
  return ImageModule(bytes, "module " + name, name, character, "");
}

ImageModule::ImageModule(const std::string& bytes, const std::string& f, const std::string& name,
                         const std::string& character, const std::string& flag)
    : impl_(std::make_unique<Impl>()) {
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  onnx::ModelProto m;
  if (!m.ParseFromString(bytes)) throw Error(f + ": not an ONNX model");
  std::map<std::string, std::string> meta;
  for (const auto& p : m.metadata_props()) meta[p.key()] = p.value();
  if (meta["fxr_module"] != name) {
    throw Error(f + ": not fxr's " + name + " module (its fxr_module metadata: '" + meta["fxr_module"] + "')");
  }
  impl_->spec = module_spec(name);
  if (meta["crops"] != crops_text(impl_->spec) || meta["targets"] != nlohmann::json(impl_->spec.targets).dump()) {
    throw Error(f + ": made for another crop or targets than this fxr's " + name + " module (retrain it)");
  }
  if (!character.empty() && meta["character"] != character) {
    throw Error(f + ": the " + name + " module was trained on character '" + meta["character"] + "', not '" +
                character + "' (retrain it, or pass " + flag + ")");
  }
  try {
    impl_->size = std::stoi(meta.at("crop_size"));
  } catch (const std::exception&) {
    throw Error(f + ": no crop_size metadata");
  }
  if (impl_->size < 16 || impl_->size > 256) throw Error(f + ": crop_size out of range");
  try {
    impl_->net = cv::dnn::readNetFromONNX(bytes.data(), bytes.size());
  } catch (const cv::Exception& e) {
    std::string msg = e.msg;  // OpenCV's messages span lines: keep the first
    if (const auto nl = msg.find('\n'); nl != std::string::npos) msg = msg.substr(0, nl);
    throw Error(f + ": OpenCV dnn cannot load it: " + msg);
  }
}

ImageModule::~ImageModule() = default;
ImageModule::ImageModule(ImageModule&&) noexcept = default;
const ModuleSpec& ImageModule::spec() const { return impl_->spec; }
int ImageModule::crop_size() const { return impl_->size; }

std::vector<float> ImageModule::forward(const float* x, size_t n) const {
  const size_t t = impl_->spec.outputs();
  const int dims[4] = {static_cast<int>(n), 1, impl_->size, impl_->size};
  const cv::Mat in(4, dims, CV_32F, const_cast<float*>(x));
  impl_->net.setInput(in, "crop");
  const cv::Mat y = impl_->net.forward("weights");
  if (y.total() != n * t) throw Error("module " + impl_->spec.name + ": the output is not [N,T]");
  return std::vector<float>(y.ptr<float>(), y.ptr<float>() + n * t);
}

std::vector<float> ImageModule::read(const uint8_t* crops, size_t n) const {
  const ModuleSpec& s = impl_->spec;
  const size_t px = size_t(impl_->size) * size_t(impl_->size), t = s.outputs();
  const bool mirrored = !s.mirror.empty();
  const size_t views = mirrored ? 2 : 1;
  std::vector<float> x(n * views * px);
  for (size_t i = 0; i < n; ++i) {
    float* a = x.data() + i * views * px;
    face::standardise_crop(crops + i * px, px, a);
    if (!mirrored) continue;
    float* b = a + px;
    for (int v = 0; v < impl_->size; ++v) {
      for (int u = 0; u < impl_->size; ++u) b[size_t(v * impl_->size + u)] = a[size_t(v * impl_->size + impl_->size - 1 - u)];
    }
  }
  const std::vector<float> y = forward(x.data(), n * views);
  if (!mirrored) return y;
  std::vector<float> out(n * t);
  for (size_t i = 0; i < n; ++i) {
    for (size_t k = 0; k < t; ++k) {
      out[i * t + k] = 0.5f * (y[(2 * i) * t + k] + y[(2 * i + 1) * t + size_t(s.mirror[k])]);
    }
  }
  return out;
}

}  // namespace fxr::train
