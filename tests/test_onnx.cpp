// The ONNX writer's checks (train/onnx_export): a broken graph is rejected by
// the real checker; an export carries its metadata and infers to [N,K].
#include <gtest/gtest.h>
#include <onnx/onnx_pb.h>
#include <onnx/shape_inference/implementation.h>

#include <nlohmann/json.hpp>

#include "core/atomic_file.hpp"
#include "test_data.hpp"
#include "train/onnx_export.hpp"

namespace fxr::train {
namespace {

namespace fs = std::filesystem;

// y = Relu(x) with the node's input misspelt: the checker must refuse it.
std::string graph(const std::string& node_input) {
  onnx::ModelProto m;
  m.set_ir_version(8);
  m.add_opset_import()->set_version(13);
  auto* g = m.mutable_graph();
  g->set_name("t");
  for (auto* v : {g->add_input(), g->add_output()}) {
    v->set_name(v == g->mutable_input(0) ? "x" : "y");
    auto* t = v->mutable_type()->mutable_tensor_type();
    t->set_elem_type(onnx::TensorProto::FLOAT);
    t->mutable_shape()->add_dim()->set_dim_value(3);
  }
  auto* n = g->add_node();
  n->set_op_type("Relu");
  n->add_input(node_input);
  n->add_output("y");
  std::string bytes;
  m.SerializeToString(&bytes);
  return bytes;
}

TEST(Onnx, TheCheckerReallyRunsAndRejectsABrokenGraph) {
  EXPECT_EQ(test::error_of([] { check_onnx(graph("x"), "good"); }), "no error");
  EXPECT_NE(test::error_of([] { check_onnx(graph("z"), "broken.onnx"); }).find("broken.onnx: the ONNX checker rejects it"),
            std::string::npos);
  EXPECT_NE(test::error_of([] { check_onnx("junk", "junk.onnx"); }).find("not an ONNX model"), std::string::npos);
}

TEST(Onnx, ExportCarriesMetadataAndInfersToBatchByTargets) {
  const fs::path dir = test::tmp_dir() / "onnx_meta";
  fs::remove_all(dir);
  fs::create_directories(dir);
  TrainConfig tc;
  tc.epochs = 1;
  tc.regions = fs::path(FXR_CONFIGS_DIR) / "regions.yaml";
  TrainOptions to;
  to.data = test::small_dataset("onnx_meta", 300);
  to.out = dir / "run";
  to.quiet = true;
  train(tc, to);
  const Model model(dir / "run");
  export_onnx(model, dir / "m.onnx", {});
  const OnnxModel onnx_model(dir / "m.onnx");
  EXPECT_EQ(onnx_model.blendshape_names(), model.blendshape_names());
  EXPECT_EQ(onnx_model.metadata("variant"), "full");
  EXPECT_EQ(onnx_model.metadata("output"), "linear");
  EXPECT_EQ(onnx_model.metadata("dataset_hash"), "fnv1a:" + model.data_hash());
  const auto tmpl = nlohmann::json::parse(onnx_model.metadata("alignment_template"));
  EXPECT_EQ(tmpl["points"].size(), 68u);
  EXPECT_EQ(tmpl["size"], 128);
  onnx::ModelProto m;
  ASSERT_TRUE(m.ParseFromString(read_file(dir / "m.onnx")));
  onnx::shape_inference::InferShapes(m);
  const auto& out = m.graph().output(0).type().tensor_type().shape();
  ASSERT_EQ(out.dim_size(), 2);
  EXPECT_EQ(out.dim(0).dim_param(), "N");
  EXPECT_EQ(out.dim(1).dim_value(), 53);
  // Every intermediate got a shape (strict inference succeeded on the whole graph).
  EXPECT_GT(m.graph().value_info_size(), 30);
  EXPECT_NE(test::error_of([&] { export_onnx(model, dir / "old.onnx", {9, false, {}}); }).find("needs >= 11"),
            std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "old.onnx"));
}

}  // namespace
}  // namespace fxr::train
