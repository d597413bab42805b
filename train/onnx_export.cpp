#include "train/onnx_export.hpp"

#include <onnx/checker.h>
#include <onnx/onnx_pb.h>
#include <onnx/shape_inference/implementation.h>

#include <map>
#include <set>
#include <nlohmann/json.hpp>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/dnn.hpp>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "train/onnx_graph.hpp"

namespace fxr::train {
namespace {

namespace fs = std::filesystem;

// The trained arrays by name.
class Arrays {
 public:
  explicit Arrays(std::vector<NamedArray> a) {
    for (auto& x : a) map_.emplace(x.name, std::move(x));
  }
  const NamedArray& operator[](const std::string& name) const {
    const auto it = map_.find(name);
    if (it == map_.end()) throw Error("export-onnx: the checkpoint has no '" + name + "'");
    return it->second;
  }
  bool has(const std::string& name) const { return map_.count(name) > 0; }

 private:
  std::map<std::string, NamedArray> map_;
};

// [B, I, O] -> [B*O, I, 1]: batched matmul weights as grouped 1x1 conv weights.
std::vector<float> as_conv_weight(const NamedArray& w) {
  const int64_t b = w.shape[0], in = w.shape[1], o = w.shape[2];
  std::vector<float> out(w.values.size());
  for (int64_t g = 0; g < b; ++g)
    for (int64_t i = 0; i < in; ++i)
      for (int64_t j = 0; j < o; ++j) out[static_cast<size_t>((g * o + j) * in + i)] = w.values[static_cast<size_t>((g * in + i) * o + j)];
  return out;
}

std::vector<float> transposed(const NamedArray& w) {  // [R, C] -> [C, R]
  const int64_t r = w.shape[0], c = w.shape[1];
  std::vector<float> out(w.values.size());
  for (int64_t i = 0; i < r; ++i)
    for (int64_t j = 0; j < c; ++j) out[static_cast<size_t>(j * r + i)] = w.values[static_cast<size_t>(i * c + j)];
  return out;
}

// The region stack: [N,136] standardised landmarks -> [N, R*H] (flat region vectors).
std::string regions_graph(Graph& g, const Arrays& a, const std::string& xn, const Model& m) {
  const NetworkSizes& z = m.sizes();
  const auto r = static_cast<int64_t>(m.regions().regions.size()), l = static_cast<int64_t>(m.regions().max_region_points());
  const int64_t k = z.kernel, c1 = z.conv1, c2 = z.conv2, h = z.hidden;
  // conv1's windows by a 0/1 selection matrix (tap 68 = past the region: zero).
  const NamedArray& taps = a["tap_index"];
  const auto n_taps = static_cast<int64_t>(taps.values.size());
  std::vector<float> select(static_cast<size_t>(kLandmarkFloats * n_taps * 2), 0.f);
  for (int64_t i = 0; i < n_taps; ++i) {
    const auto t = static_cast<int64_t>(taps.values[static_cast<size_t>(i)]);
    if (t >= 68) continue;
    select[static_cast<size_t>((2 * t) * n_taps * 2 + 2 * i)] = 1.f;
    select[static_cast<size_t>((2 * t + 1) * n_taps * 2 + 2 * i + 1)] = 1.f;
  }
  std::string t = g.apply("MatMul", {xn, g.constant("tap_select", {kLandmarkFloats, n_taps * 2}, select)});
  t = g.reshape(t, {r, l, k * 2});
  onnx::NodeProto* tr = g.op("Transpose", {t});
  Graph::attr(tr, "perm", std::vector<int64_t>{0, 1, 3, 2});
  t = g.reshape(tr->output(0), {r * k * 2, l});
  t = g.leaky(g.conv(t, g.constant("conv1_w", {r * c1, k * 2, 1}, as_conv_weight(a["conv1_w"])),
                     g.constant("conv1_b", {r * c1}, a["conv1_b"].values), r, 1));
  // Padded positions zeroed, as the network's mask (full-shape constants:
  // OpenCV 4.6 broadcasts only over the batch).
  const NamedArray& mask = a["conv_mask"];  // [1,R,1,L]
  auto full_mask = [&](int64_t channels, const std::string& name) {
    std::vector<float> v;
    for (int64_t ri = 0; ri < r; ++ri)
      for (int64_t c = 0; c < channels; ++c)
        for (int64_t li = 0; li < l; ++li) v.push_back(mask.values[static_cast<size_t>(ri * l + li)]);
    return g.constant(name, {1, r * channels, l}, v);
  };
  t = g.apply("Mul", {t, full_mask(c1, "mask1")});
  t = g.leaky(g.conv(t, g.constant("conv2_w", {r * c2, c1, k}, a["conv2_w"].values),
                     g.constant("conv2_b", {r * c2}, a["conv2_b"].values), r, k));
  t = g.apply("Mul", {t, full_mask(c2, "mask2")});
  t = g.reshape(t, {r * c2 * l, 1});
  t = g.leaky(g.conv(t, g.constant("region_w", {r * h, c2 * l, 1}, as_conv_weight(a["region_w"])),
                     g.constant("region_b", {r * h}, a["region_b"].values), r, 1));
  return g.reshape(t, {r * h});
}

// The shared MLP of none and conv: mlp0..mlp{layers-1}, LeakyReLU between.
std::string mlp(Graph& g, const Arrays& a, std::string t, int layers) {
  for (int i = 0; i < layers; ++i) {
    const std::string w = "mlp" + std::to_string(i) + "_w", b = "mlp" + std::to_string(i) + "_b";
    t = g.gemm(t, g.constant(w, a[w].shape, a[w].values), g.constant(b, a[b].shape, a[b].values));
    if (i + 1 < layers) t = g.leaky(t);
  }
  return t;
}

std::string concat(Graph& g, const std::vector<std::string>& parts) {
  onnx::NodeProto* n = g.op("Concat", parts);
  Graph::attr(n, "axis", int64_t{1});
  return n->output(0);
}

// Groups and per-target heads of `full`: [N, R*H] -> [N, K] logits.
std::string full_graph(Graph& g, const Arrays& a, const std::string& rv, const std::string& ctx, const Model& m) {
  const RegionMap& regions = m.regions();
  const NetworkSizes& z = m.sizes();
  const auto r = static_cast<int64_t>(regions.regions.size()), gn = static_cast<int64_t>(regions.groups.size());
  const int64_t h = z.hidden, hh = z.head_hidden;
  const auto k = static_cast<int64_t>(regions.target_names.size());
  std::string sources = rv;
  if (gn > 0) {
    const auto gr = static_cast<int64_t>(std::max<size_t>(1, regions.max_group_regions()));
    std::vector<float> select(static_cast<size_t>(r * h * gn * gr * h), 0.f);
    for (int64_t gi = 0; gi < gn; ++gi) {
      const auto& members = regions.groups[static_cast<size_t>(gi)].regions;
      for (size_t j = 0; j < members.size(); ++j)
        for (int64_t e = 0; e < h; ++e) {
          const int64_t row = members[j] * h + e, col = (gi * gr + static_cast<int64_t>(j)) * h + e;
          select[static_cast<size_t>(row * gn * gr * h + col)] = 1.f;
        }
    }
    std::string t = g.apply("MatMul", {rv, g.constant("group_select", {r * h, gn * gr * h}, select)});
    t = g.reshape(t, {gn * gr * h, 1});
    t = g.leaky(g.conv(t, g.constant("group_w", {gn * h, gr * h, 1}, as_conv_weight(a["group_w"])),
                       g.constant("group_b", {gn * h}, a["group_b"].values), gn, 1));
    sources = concat(g, {rv, g.reshape(t, {gn * h})});
  }
  sources = g.reshape(sources, {r + gn, h});
  // One Gemm per source for its targets' first layers, a grouped 1x1 conv for
  // their second; outputs in source order, put back by a permutation matmul.
  std::vector<std::string> outs;
  std::vector<int64_t> order;
  for (int s = 0; s < static_cast<int>(regions.sources()); ++s) {
    const std::string name = regions.source_name(s);
    if (!a.has("head1_w_" + name)) continue;
    const NamedArray& w1 = a["head1_w_" + name];  // [H, K_s*hh]
    const int64_t ks = w1.shape[1] / hh;
    onnx::NodeProto* pick = g.op("Gather", {sources, g.ints("source_" + name, {s}, true)});
    Graph::attr(pick, "axis", int64_t{1});
    // (OpenCV keeps Gather's axis: a Reshape makes the pick [N,H] for Concat.)
    const std::string in = ctx.empty() ? pick->output(0) : concat(g, {g.reshape(pick->output(0), {h}), ctx});
    std::string t = g.leaky(g.gemm(in, g.constant("head1_w_" + name, {ks * hh, w1.shape[0]}, transposed(w1)),
                                   g.constant("head1_b_" + name, {ks * hh}, a["head1_b_" + name].values)));
    t = g.conv(g.reshape(t, {ks * hh, 1}), g.constant("head2_w_" + name, {ks, hh, 1}, a["head2_w_" + name].values),
               g.constant("head2_b_" + name, {ks}, a["head2_b_" + name].values), ks, 1);
    outs.push_back(g.reshape(t, {ks}));
    for (size_t t2 = 0; t2 < regions.target_source.size(); ++t2) {
      if (regions.target_source[t2] == s) order.push_back(static_cast<int64_t>(t2));
    }
  }
  std::vector<float> perm(static_cast<size_t>(k * k), 0.f);
  for (size_t i = 0; i < order.size(); ++i) perm[i * static_cast<size_t>(k) + static_cast<size_t>(order[i])] = 1.f;
  return g.apply("MatMul", {concat(g, outs), g.constant("unsort", {k, k}, perm)});
}

// The Reasonable-Array zeroing, pair by pair in apply()'s order: where both
// weights of a forbidden pair are > 0, the smaller (the second on a tie)
// becomes 0. Arithmetic on 0/1 indicators (Relu(Sign(.))), so it runs in
// OpenCV dnn too, and exact: each weight is multiplied by exactly 0 or 1.
std::string postprocess_graph(Graph& g, std::string w, int64_t k, const std::vector<std::pair<int, int>>& pairs) {
  auto step = [&](const std::string& x) { return g.apply("Relu", {g.apply("Sign", {x})}); };  // 1 if x > 0 else 0
  for (size_t i = 0; i < pairs.size(); ++i) {
    const auto [pa, pb] = pairs[i];
    const std::string id = std::to_string(i);
    auto column = [&](int c, const std::string& tag) {  // [N,1]
      onnx::NodeProto* n = g.op("Gather", {w, g.ints("col" + tag + id, {c}, true)});
      Graph::attr(n, "axis", int64_t{1});
      return g.reshape(n->output(0), {1});
    };
    const std::string wa = column(pa, "a"), wb = column(pb, "b");
    const std::string both = g.apply("Mul", {step(wa), step(wb)});
    const std::string a_smaller = step(g.apply("Sub", {wb, wa}));
    const std::string za = g.apply("Mul", {both, a_smaller});
    const std::string zb = g.apply("Sub", {both, za});
    // drop [N,K] = [za zb] @ [e_a; e_b]; w - w * drop (all exact: 0/1 factors).
    std::vector<float> e(static_cast<size_t>(2 * k), 0.f);
    e[static_cast<size_t>(pa)] = 1.f;
    e[static_cast<size_t>(k + pb)] = 1.f;
    const std::string drop = g.apply("MatMul", {concat(g, {za, zb}), g.constant("e" + id, {2, k}, e)});
    w = g.apply("Sub", {w, g.apply("Mul", {w, drop})});
  }
  return w;
}

}  // namespace

void check_onnx(const std::string& bytes, const std::string& what) {
  onnx::ModelProto m;
  if (!m.ParseFromString(bytes)) throw Error(what + ": not an ONNX model (protobuf does not parse)");
  try {
    onnx::checker::check_model(m);
    onnx::ShapeInferenceOptions strict{true, 1, false};
    onnx::shape_inference::InferShapes(m, onnx::OpSchemaRegistry::Instance(), strict);
  } catch (const std::exception& e) {
    std::string msg = e.what();
    if (const auto nl = msg.find('\n'); nl != std::string::npos) msg = msg.substr(0, nl);
    throw Error(what + ": the ONNX checker rejects it: " + msg);
  }
}

void export_onnx(const Model& model, const fs::path& out, const ExportOptions& opts) {
  if (opts.opset < kMinOpset) {
    throw Error("export-onnx: opset " + std::to_string(opts.opset) + " is too old, the graph needs >= " +
                std::to_string(kMinOpset));
  }
  if (opts.opset > 17) throw Error("export-onnx: opset " + std::to_string(opts.opset) + " is newer than libonnx 1.12 knows (17)");
  check_writable(out);
  const Arrays a(model.arrays());
  const auto k = static_cast<int64_t>(model.blendshape_names().size());
  onnx::ModelProto m;
  onnx::GraphProto* gp = start_model(m, opts.opset, "fxr_" + variant_name(model.variant()));
  Graph g(gp);
  tensor_io(gp->add_input(), "landmarks", {68, 2});
  tensor_io(gp->add_output(), "weights", {k});
  // Logits of one view from its standardised [N,136] landmarks.
  auto logits_of = [&](const std::string& xn) {
    const NetworkSizes& z = model.sizes();
    std::string ctx;
    if (model.variant() != Variant::None && z.context > 0) {
      ctx = g.leaky(g.gemm(xn, g.constant("ctx0_w", a["ctx0_w"].shape, a["ctx0_w"].values),
                           g.constant("ctx0_b", a["ctx0_b"].shape, a["ctx0_b"].values)));
      ctx = g.leaky(g.gemm(ctx, g.constant("ctx1_w", a["ctx1_w"].shape, a["ctx1_w"].values),
                           g.constant("ctx1_b", a["ctx1_b"].shape, a["ctx1_b"].values)));
    }
    switch (model.variant()) {
      case Variant::None: return mlp(g, a, xn, 3);
      case Variant::Conv: {
        const std::string rv = regions_graph(g, a, xn, model);
        return mlp(g, a, ctx.empty() ? rv : concat(g, {rv, ctx}), 2);
      }
      case Variant::Full: return full_graph(g, a, regions_graph(g, a, xn, model), ctx, model);
    }
    return std::string();
  };
  const std::string flat = g.apply("Reshape", {"landmarks", g.ints("flat136", {-1, kLandmarkFloats})});
  // (x - mean) * scale on [N,136] with [136] constants: OpenCV 4.6 reads them
  // as a per-channel shift and scale (a [1,68,2] one it cannot broadcast).
  auto standardised = [&](const std::string& x) {
    std::vector<float> neg(kLandmarkFloats);
    for (size_t c = 0; c < kLandmarkFloats; ++c) neg[c] = -a["input_mean"].values[c];
    return g.apply("Mul", {g.apply("Add", {x, g.constant("input_shift", {kLandmarkFloats}, neg)}),
                           g.constant("input_scale", {kLandmarkFloats}, a["input_scale"].values)});
  };
  std::string logits = logits_of(standardised(flat));
  if (model.sizes().symmetric) {
    // The mirror image (a signed permutation of the 136 coordinates plus the
    // frame's width - 1 on x: one Gemm), its logits put back in the face's
    // target order, and the mean of both views, as the network does.
    const NamedArray& mp = a["mirror_points"];
    const float width = a["mirror_offset"].values[0];
    std::vector<float> flip(kLandmarkFloats * kLandmarkFloats, 0.f), shift(kLandmarkFloats, 0.f);  // flip [out, in]
    for (size_t j = 0; j < 68; ++j) {
      const auto from = static_cast<size_t>(mp.values[j]);
      flip[(2 * j) * kLandmarkFloats + 2 * from] = -1.f;
      flip[(2 * j + 1) * kLandmarkFloats + 2 * from + 1] = 1.f;
      shift[2 * j] = width;
    }
    const std::string mirrored = g.gemm(flat, g.constant("mirror_flip", {kLandmarkFloats, kLandmarkFloats}, flip), g.constant("mirror_shift", {kLandmarkFloats}, shift));
    const NamedArray& mt = a["mirror_targets"];
    std::vector<float> swap(static_cast<size_t>(k * k), 0.f);
    for (int64_t t = 0; t < k; ++t) swap[static_cast<size_t>(static_cast<int64_t>(mt.values[static_cast<size_t>(t)]) * k + t)] = 1.f;
    const std::string back = g.apply("MatMul", {logits_of(standardised(mirrored)), g.constant("mirror_swap", {k, k}, swap)});
    logits = g.apply("Mul", {g.apply("Add", {logits, back}), g.constant("half", {1}, {0.5f})});
  }
  // Sigmoid, or the linear output clamped to [0,1] as Relu(x) - Relu(x - 1)
  // (exact, and OpenCV 4.6 cannot read Clip's min/max inputs).
  const std::string name = opts.with_postprocess ? "" : "weights";
  std::string w;
  if (model.output() == Output::Sigmoid) {
    w = g.apply("Sigmoid", {logits}, name);
  } else {
    const std::string above = g.apply("Relu", {g.apply("Sub", {logits, g.constant("one", {1}, {1.f})})});
    w = g.apply("Sub", {g.apply("Relu", {logits}), above}, name);
  }
  if (opts.with_postprocess) {
    postprocess_graph(g, w, k, opts.forbidden_pairs);
    gp->mutable_node(gp->node_size() - 1)->set_output(0, "weights");
  }
  nlohmann::json names = model.blendshape_names(), tmpl;
  tmpl["size"] = model.alignment().size;
  tmpl["fit_indices"] = model.alignment().fit_indices;
  for (const auto& p : model.alignment().points) tmpl["points"].push_back({p.x(), p.y()});
  add_meta(m, "blendshape_names", names.dump());
  add_meta(m, "variant", variant_name(model.variant()));
  add_meta(m, "output", output_name(model.output()));
  add_meta(m, "fxr_version", FXR_VERSION);
  add_meta(m, "alignment_template", tmpl.dump());
  add_meta(m, "dataset_hash", "fnv1a:" + model.data_hash());
  add_meta(m, "postprocess", opts.with_postprocess ? "reasonable_array" : "none");
  add_meta(m, "input", "landmarks [N,68,2]: the 68 iBUG points aligned (similarity fit on alignment_template's "
                       "fit_indices) into the template's size x size frame, pixels");
  std::string bytes;
  if (!m.SerializeToString(&bytes)) throw Error("export-onnx: cannot serialise the model");
  check_onnx(bytes, out.string());
  write_file_atomic(out, bytes);
}

struct OnnxModel::Impl {
  mutable cv::dnn::Net net;
  std::vector<std::string> names;
  std::map<std::string, std::string> meta;
};

OnnxModel::OnnxModel(const fs::path& file) : impl_(std::make_unique<Impl>()) {
  // Failures become one fxr::Error line; OpenCV's own log would add more.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  const std::string bytes = read_file(file);
  onnx::ModelProto m;
  if (!m.ParseFromString(bytes)) throw Error(file.string() + ": not an ONNX model");
  for (const auto& p : m.metadata_props()) impl_->meta[p.key()] = p.value();
  try {
    impl_->names = nlohmann::json::parse(impl_->meta.at("blendshape_names")).get<std::vector<std::string>>();
  } catch (const std::exception&) {
    throw Error(file.string() + ": no blendshape_names metadata (not exported by fxr export-onnx?)");
  }
  try {
    impl_->net = cv::dnn::readNetFromONNX(bytes.data(), bytes.size());
  } catch (const cv::Exception& e) {
    std::string msg = e.msg;  // OpenCV's messages span lines: keep the node's
    const auto node = msg.find("Node [");
    if (node != std::string::npos) msg = msg.substr(node);
    if (const auto nl = msg.find('\n'); nl != std::string::npos) msg = msg.substr(0, nl);
    throw Error(file.string() + ": OpenCV dnn cannot load it: " + msg);
  }
}

OnnxModel::~OnnxModel() = default;
OnnxModel::OnnxModel(OnnxModel&&) noexcept = default;

std::vector<float> OnnxModel::predict(const float* aligned, size_t n, size_t batch) const {
  if (batch == 0) throw Error("onnx: a batch of at least one sample");
  const size_t k = impl_->names.size();
  std::vector<float> out(n * k);
  for (size_t b = 0; b < n; b += batch) {
    const int m = static_cast<int>(std::min(batch, n - b));
    const int dims[3] = {m, 68, 2};
    const cv::Mat in(3, dims, CV_32F, const_cast<float*>(aligned + b * kLandmarkFloats));
    impl_->net.setInput(in, "landmarks");
    const cv::Mat y = impl_->net.forward("weights");
    if (y.total() != static_cast<size_t>(m) * k) throw Error("onnx: the model's output is not [N,K]");
    std::copy_n(y.ptr<float>(), static_cast<size_t>(m) * k, out.begin() + static_cast<std::ptrdiff_t>(b * k));
  }
  return out;
}

const std::vector<std::string>& OnnxModel::blendshape_names() const { return impl_->names; }

std::string OnnxModel::metadata(const std::string& key) const {
  const auto it = impl_->meta.find(key);
  return it == impl_->meta.end() ? "" : it->second;
}

}  // namespace fxr::train
