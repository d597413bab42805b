#pragma once
// Building ONNX graphs with libonnx's protobuf classes (internal to train/):
// the landmark network's export and the image modules' share it.
#include <onnx/onnx_pb.h>

#include <set>
#include <string>
#include <vector>

#include "train/variant.hpp"

namespace fxr::train {

// An fxr model at `opset` (the default domain) with an empty graph named `name`.
inline onnx::GraphProto* start_model(onnx::ModelProto& m, int64_t opset, const std::string& name) {
  m.set_ir_version(8);
  m.set_producer_name("fxr");
  m.set_producer_version(FXR_VERSION);
  auto* o = m.add_opset_import();
  o->set_domain("");
  o->set_version(opset);
  onnx::GraphProto* g = m.mutable_graph();
  g->set_name(name);
  return g;
}

// A float32 input or output [N, dims...] (N free).
inline void tensor_io(onnx::ValueInfoProto* v, const std::string& name, const std::vector<int64_t>& dims) {
  v->set_name(name);
  auto* t = v->mutable_type()->mutable_tensor_type();
  t->set_elem_type(onnx::TensorProto::FLOAT);
  auto* shape = t->mutable_shape();
  shape->add_dim()->set_dim_param("N");
  for (int64_t d : dims) shape->add_dim()->set_dim_value(d);
}

// A metadata_props entry.
inline void add_meta(onnx::ModelProto& m, const std::string& key, const std::string& value) {
  auto* p = m.add_metadata_props();
  p->set_key(key);
  p->set_value(value);
}


// Nodes and initialisers, each output named after its node.
class Graph {
 public:
  explicit Graph(onnx::GraphProto* g) : g_(g) {}

  // Initialisers are added once by name: the two views of a symmetric
  // network share their weights.
  std::string constant(const std::string& name, const std::vector<int64_t>& shape, const std::vector<float>& v) {
    if (!names_.insert(name).second) return name;
    onnx::TensorProto* t = g_->add_initializer();
    t->set_name(name);
    t->set_data_type(onnx::TensorProto::FLOAT);
    for (int64_t d : shape) t->add_dims(d);
    t->set_raw_data(std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float)));
    return name;
  }
  std::string ints(const std::string& name, const std::vector<int64_t>& v, bool scalar = false) {
    if (!names_.insert(name).second) return name;
    onnx::TensorProto* t = g_->add_initializer();
    t->set_name(name);
    t->set_data_type(onnx::TensorProto::INT64);
    if (!scalar) t->add_dims(static_cast<int64_t>(v.size()));
    for (int64_t x : v) t->add_int64_data(x);
    return name;
  }
  onnx::NodeProto* op(const std::string& type, const std::vector<std::string>& in, const std::string& out = "") {
    onnx::NodeProto* n = g_->add_node();
    n->set_op_type(type);
    for (const auto& i : in) n->add_input(i);
    n->add_output(out.empty() ? type + "_" + std::to_string(g_->node_size()) : out);
    n->set_name(n->output(0));
    return n;
  }
  std::string apply(const std::string& type, const std::vector<std::string>& in, const std::string& out = "") {
    return op(type, in, out)->output(0);
  }
  static void attr(onnx::NodeProto* n, const std::string& name, int64_t v) {
    auto* a = n->add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::INT);
    a->set_i(v);
  }
  static void attr(onnx::NodeProto* n, const std::string& name, float v) {
    auto* a = n->add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::FLOAT);
    a->set_f(v);
  }
  static void attr(onnx::NodeProto* n, const std::string& name, const std::vector<int64_t>& v) {
    auto* a = n->add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::INTS);
    for (int64_t x : v) a->add_ints(x);
  }

  std::string leaky(const std::string& x) {
    onnx::NodeProto* n = op("LeakyRelu", {x});
    attr(n, "alpha", static_cast<float>(kLeakySlope));
    return n->output(0);
  }
  // Reshape keeping the batch (0 = copy the input's dimension).
  std::string reshape(const std::string& x, std::vector<int64_t> rest) {
    rest.insert(rest.begin(), 0);
    return apply("Reshape", {x, ints("shape_" + std::to_string(g_->node_size()), rest)});
  }
  // y = x W^T + b with W [out, in].
  std::string gemm(const std::string& x, const std::string& w, const std::string& b) {
    onnx::NodeProto* n = op("Gemm", {x, w, b});
    attr(n, "transB", int64_t{1});
    return n->output(0);
  }
  // Grouped 1D conv over [N, C, L].
  std::string conv(const std::string& x, const std::string& w, const std::string& b, int64_t groups, int64_t kernel) {
    onnx::NodeProto* n = op("Conv", {x, w, b});
    attr(n, "group", groups);
    attr(n, "kernel_shape", std::vector<int64_t>{kernel});
    attr(n, "pads", std::vector<int64_t>{kernel / 2, kernel / 2});
    return n->output(0);
  }

 private:
  onnx::GraphProto* g_;
  std::set<std::string> names_;
};

}  // namespace fxr::train
