// The landmarks-to-weights networks, the trainer and the metrics (train/).
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "core/atomic_file.hpp"
#include "render/face_renderer.hpp"
#include "test_data.hpp"
#include "train/metrics.hpp"
#include "train/network.hpp"
#include "train/trainer.hpp"

namespace fxr::train {
namespace {

namespace fs = std::filesystem;
using test::error_of;

const fs::path kConfigs = FXR_CONFIGS_DIR;

RegionMap ict_regions() {
  std::vector<std::string> names;
  for (const auto& t : test::ict().targets) names.push_back(t.name);
  return load_region_map(kConfigs / "regions.yaml", names);
}

using test::small_dataset;

TrainConfig fast_config(const std::string& variant, int epochs) {
  TrainConfig c;
  c.variant = variant;
  c.epochs = epochs;
  c.lr = 1e-3;
  c.regions = kConfigs / "regions.yaml";
  return c;
}

torch::Tensor param(LandmarkNet& net, const std::string& name) { return net->named_parameters()[name]; }

TEST(Regions, IctMapCoversEveryTargetAndRejectsOtherBlendshapeSets) {
  const RegionMap m = ict_regions();
  EXPECT_EQ(m.regions.size(), 8u);
  EXPECT_EQ(m.target_source.size(), 53u);
  EXPECT_EQ(m.source_name(m.target_source[26]), "mouth");  // jawOpen
  std::vector<std::string> names;
  for (const auto& t : test::ict().targets) names.push_back(t.name);
  std::vector<std::string> fewer(names.begin() + 1, names.end());
  EXPECT_NE(error_of([&] { load_region_map(kConfigs / "regions.yaml", fewer); }).find("browDownLeft"), std::string::npos);
  std::vector<std::string> more = names;
  more.push_back("tongueOut");
  EXPECT_NE(error_of([&] { load_region_map(kConfigs / "regions.yaml", more); }).find("'tongueOut' of the data is not mapped"),
            std::string::npos);
  EXPECT_NE(error_of([&] { parse_region_map("regions: {a: [70]}\ntargets: {}", "x.yaml", {}); }).find("not in 0..67"),
            std::string::npos);
  EXPECT_NE(error_of([&] { parse_region_map("regions: {a: [1]}\ngroups: {g: [a, b]}\ntargets: {}", "x.yaml", {}); })
                .find("'b' is not a region"),
            std::string::npos);
  EXPECT_NE(error_of([&] { parse_region_map("regionz: {}", "x.yaml", {}); }).find("unknown key 'regionz'"),
            std::string::npos);
}

// Every target mapped to one side's region moves that region's landmarks more
// than the mirrored region's: the left/right convention is the character's.
TEST(Regions, SidedTargetsReadFromTheSideTheyMove) {
  const Character& c = test::ict();
  const RegionMap m = ict_regions();
  render::RenderConfig rc;
  rc.threads = 1;
  render::FaceRenderer r(c, rc);
  const auto neutral = r.project_landmarks({}, {});
  auto mirror = [](const std::string& n) {
    if (n.ends_with("_left")) return n.substr(0, n.size() - 5) + "_right";
    if (n.ends_with("_right")) return n.substr(0, n.size() - 6) + "_left";
    return std::string();
  };
  int checked = 0;
  for (size_t t = 0; t < c.targets.size(); ++t) {
    const auto s = static_cast<size_t>(m.target_source[t]);
    if (s >= m.regions.size() || c.targets[t].name.starts_with("eyeLook")) continue;  // gaze barely moves lids
    const std::string other = mirror(m.regions[s].name);
    if (other.empty()) continue;
    const auto it = std::find_if(m.regions.begin(), m.regions.end(), [&](const Region& x) { return x.name == other; });
    const auto moved = r.project_landmarks({{t, 1.0f}}, {});
    auto motion = [&](const Region& reg) {
      double sum = 0;
      for (int j : reg.points) sum += static_cast<double>((moved.points[j] - neutral.points[j]).norm());
      return sum;
    };
    EXPECT_GT(motion(m.regions[s]), 2 * motion(*it)) << c.targets[t].name;
    ++checked;
  }
  EXPECT_GE(checked, 14);
}

TEST(Network, ShapesAndParameterCountsPerVariant) {
  const RegionMap m = ict_regions();
  const NetworkSizes z;  // 32, 32, 3, 64, 32, 256
  const int64_t k = 53, r = 8, points = 51, h = z.hidden;
  const int64_t convs = r * (z.conv1 * 2 * z.kernel + z.conv1) + r * (z.conv2 * z.conv1 * z.kernel + z.conv2) +
                        z.conv2 * points * h + r * h;
  const int64_t expected_none = 136 * 256 + 256 + 256 * 256 + 256 + 256 * k + k;
  const int64_t expected_conv = convs + r * h * 256 + 256 + 256 * k + k;
  // Groups mouth (2 regions) and nose_area (2); heads h -> 32 -> 1.
  const int64_t expected_full = convs + 2 * (2 * h * h + h) + k * (h * 32 + 32 + 32 + 1);
  const std::map<Variant, int64_t> expected{{Variant::None, expected_none}, {Variant::Conv, expected_conv},
                                            {Variant::Full, expected_full}};
  for (const auto& [v, count] : expected) {
    LandmarkNet net(v, m, z, 128);
    net->initialise(1);
    EXPECT_EQ(net->parameter_count(), count) << variant_name(v);
    const torch::Tensor y = net->forward(torch::rand({5, 68, 2}) * 128);
    EXPECT_EQ(y.sizes(), (std::vector<int64_t>{5, k}));
    EXPECT_GT(y.min().item<float>(), 0.f);
    EXPECT_LT(y.max().item<float>(), 1.f);
  }
  EXPECT_NE(error_of([] { parse_variant("fancy"); }).find("unknown network variant 'fancy'"), std::string::npos);
}

TEST(Network, InitialisationIsSeededAndPaddingStaysZero) {
  const RegionMap m = ict_regions();
  LandmarkNet a(Variant::Full, m, NetworkSizes{}, 128), b(Variant::Full, m, NetworkSizes{}, 128), c(Variant::Full, m, NetworkSizes{}, 128);
  a->initialise(7);
  b->initialise(7);
  c->initialise(8);
  const torch::Tensor x = torch::rand({3, 68, 2}) * 128;
  EXPECT_TRUE(torch::equal(a->forward(x), b->forward(x)));
  EXPECT_FALSE(torch::equal(a->forward(x), c->forward(x)));
  // region_w rows of padded positions (l >= region length) are zero; Xavier bound holds elsewhere.
  const torch::Tensor w = param(a, "region_w");  // [R, C2*L, H]
  const int64_t l = 12, c2 = 32;
  for (size_t r = 0; r < m.regions.size(); ++r) {
    const auto len = static_cast<int64_t>(m.regions[r].points.size());
    const torch::Tensor rows = w[static_cast<int64_t>(r)].view({c2, l, -1});
    EXPECT_EQ(rows.narrow(1, len, l - len).abs().sum().item<float>(), 0.f) << m.regions[r].name;
    const double bound = std::sqrt(6.0 / static_cast<double>(c2 * len + 64));
    EXPECT_LE(rows.narrow(1, 0, len).abs().max().item<float>(), bound);
    EXPECT_GT(rows.narrow(1, 0, len).abs().max().item<float>(), 0.9 * bound);
  }
}

// The batched form (grouped conv over padded regions, stacked heads by einsum)
// equals the plain loop over regions, groups and targets with each piece's own
// weights: the padding and masking change nothing.
TEST(Network, BatchedRegionsGroupsAndHeadsEqualTheLoopForm) {
  const RegionMap m = ict_regions();
  const NetworkSizes z;
  for (Variant v : {Variant::Conv, Variant::Full}) {
    LandmarkNet net(v, m, z, 128);
    net->initialise(3);
    torch::NoGradGuard no_grad;
    // Perturb every parameter (biases too) so zero biases hide nothing.
    for (auto& p : net->parameters()) p.add_(torch::randn_like(p) * 0.05 * (p != 0).to(torch::kFloat));
    for (auto& p : net->named_parameters()) {
      if (p.key().ends_with("_b")) p.value().add_(torch::randn_like(p.value()) * 0.1);
    }
    const torch::Tensor x = torch::rand({4, 68, 2}) * 128;
    const torch::Tensor xn = net->normalise(x);
    const int64_t c1 = z.conv1, c2 = z.conv2, h = z.hidden, l = 12;
    std::vector<torch::Tensor> region_vec;
    for (size_t r = 0; r < m.regions.size(); ++r) {
      const auto& pts = m.regions[r].points;
      const auto len = static_cast<int64_t>(pts.size()), ri = static_cast<int64_t>(r);
      torch::Tensor t = xn.index_select(1, torch::tensor(std::vector<int64_t>(pts.begin(), pts.end()))).permute({0, 2, 1});
      // conv1 is stored as [R, (tap, coordinate), C1]; as a conv weight [C1, 2, k]:
      const torch::Tensor w1 = param(net, "conv1_w")[ri].view({3, 2, c1}).permute({2, 1, 0});
      t = torch::leaky_relu(torch::conv1d(t, w1, param(net, "conv1_b")[ri].view({c1}), 1, 1), 0.01);
      t = torch::leaky_relu(torch::conv1d(t, param(net, "conv2_w").narrow(0, ri * c2, c2),
                                          param(net, "conv2_b").narrow(0, ri * c2, c2), 1, 1), 0.01);
      const torch::Tensor w = param(net, "region_w")[ri].view({c2, l, h}).narrow(1, 0, len).reshape({c2 * len, h});
      region_vec.push_back(torch::leaky_relu(t.reshape({4, c2 * len}).matmul(w) + param(net, "region_b")[ri], 0.01));
    }
    const torch::Tensor batched_regions = net->region_features(xn);
    for (size_t r = 0; r < region_vec.size(); ++r) {
      EXPECT_LT((batched_regions.select(1, static_cast<int64_t>(r)) - region_vec[r]).abs().max().item<float>(), 1e-5f);
    }
    if (v == Variant::Conv) continue;
    std::vector<torch::Tensor> sources = region_vec;
    for (size_t g = 0; g < m.groups.size(); ++g) {
      std::vector<torch::Tensor> parts;
      for (int r : m.groups[g].regions) parts.push_back(region_vec[static_cast<size_t>(r)]);
      const auto n = static_cast<int64_t>(parts.size()), gi = static_cast<int64_t>(g);
      const torch::Tensor w = param(net, "group_w")[gi].narrow(0, 0, n * h);
      sources.push_back(torch::leaky_relu(torch::cat(parts, 1).matmul(w) + param(net, "group_b")[gi], 0.01));
    }
    std::vector<torch::Tensor> outputs;
    for (size_t t = 0; t < m.target_source.size(); ++t) {
      const int s = m.target_source[t];
      int64_t i = 0;  // the target's place among its source's heads
      for (size_t u = 0; u < t; ++u) i += m.target_source[u] == s;
      const std::string src_name = m.source_name(s);
      const int64_t hh = z.head_hidden;
      const torch::Tensor w1 = param(net, "head1_w_" + src_name).narrow(1, i * hh, hh);
      const torch::Tensor b1 = param(net, "head1_b_" + src_name).narrow(0, i * hh, hh);
      const torch::Tensor hid = torch::leaky_relu(sources[static_cast<size_t>(s)].matmul(w1) + b1, 0.01);
      outputs.push_back(torch::sigmoid(hid.matmul(param(net, "head2_w_" + src_name)[i]) + param(net, "head2_b_" + src_name)[i]));
    }
    const torch::Tensor loop = torch::stack(outputs, 1);
    EXPECT_LT((net->forward(x) - loop).abs().max().item<float>(), 1e-6f);
  }
}

TEST(Network, LossEqualsTheHandComputedValue) {
  const torch::Tensor pred = torch::tensor({0.5f, 0.2f, 0.0f, 0.9f, 0.1f, 0.3f}).view({2, 3});
  const torch::Tensor truth = torch::tensor({1.0f, 0.0f, 0.0f, 0.5f, 0.0f, 0.0f}).view({2, 3});
  // Squared errors 0.25 0.04 0 / 0.16 0.01 0.09: all = 0.55/6, active = (0.25+0.16)/2.
  auto [loss, all, active] = loss_terms(pred, truth, 1.0, 0.1);
  EXPECT_NEAR(all.item<double>(), 0.55 / 6, 1e-7);
  EXPECT_NEAR(active.item<double>(), 0.205, 1e-7);
  EXPECT_NEAR(loss.item<double>(), 0.55 / 6 + 0.0205, 1e-7);
  auto [l0, a0, act0] = loss_terms(pred, torch::zeros({2, 3}), 1.0, 0.1);
  EXPECT_EQ(act0.item<float>(), 0.f);  // no active truth: the term is 0, not NaN
}

// The network can fit: 64 samples, full batch, to a small fraction of the
// loss of predicting nothing (the grouped heads see only their regions, so
// memorising 64 poses takes longer than for one MLP).
TEST(Network, OverfitsSixtyFourSamples) {
  const Dataset d = read_dataset(small_dataset("overfit", 64));
  const RegionMap m = ict_regions();
  LandmarkNet net(Variant::Full, m, NetworkSizes{}, 128);
  net->initialise(1);
  torch::set_num_threads(1);
  const torch::Tensor x = torch::from_blob(const_cast<float*>(d.landmarks.data()), {64, 68, 2}).clone();
  const torch::Tensor y = torch::from_blob(const_cast<float*>(d.weights.data()), {64, 53}).clone();
  FusedAdam adam(net->parameters(), {2e-3, 0.9, 0.999, 1e-8, 0});
  const double nothing = loss_terms(torch::zeros_like(y), y, 1.0, 0.1)[0].item<double>();
  double last = 0;
  for (int step = 0; step < 1500; ++step) {
    auto [loss, all, active] = loss_terms(net->forward(x), y, 1.0, 0.1);
    loss.backward();
    adam.step();
    last = loss.item<double>();
    if (step % 200 == 0) std::printf("step %d loss %.5f\n", step, last);
  }
  const double mse = loss_terms(net->forward(x), y, 1.0, 0.1)[1].item<double>();
  std::printf("loss %.5f (predicting nothing: %.5f), weight MSE %.6f\n", last, nothing, mse);
  EXPECT_LT(last, 0.2 * nothing);
  EXPECT_LT(mse, 5e-3);  // predicting nothing: ~0.019
}

// The fused optimizer is torch's Adam (L2 weight decay), step for step, on
// the same gradients and from the same parameters each step. Two things are
// rounding, not the optimizer, and are kept out:
// - Two backward passes may differ in the last bit where threads sum in
//   another order: b gets a's gradients.
// - Where the loss gradient and the weight decay nearly cancel (a few of the
//   260k weights, by chance), Adam's step is lr * g / (|g| + eps). One ulp of
//   g (torch may fuse grad + wd * p into one FMA, fxr rounds twice)
//   then moves the step by lr * 1e-12 / eps. With the training eps (1e-10)
//   that is 1e-5; with eps 1e-8 it stays below 1e-7.
TEST(Network, FusedAdamEqualsTorchAdam) {
  const RegionMap m = ict_regions();
  LandmarkNet a(Variant::Full, m, NetworkSizes{}, 128), b(Variant::Full, m, NetworkSizes{}, 128);
  a->initialise(2);
  b->initialise(2);
  FusedAdam fused(a->parameters(), {1e-3, 0.5, 0.999, 1e-8, 1e-4});
  torch::optim::Adam ref(b->parameters(),
                         torch::optim::AdamOptions(1e-3).betas({0.5, 0.999}).eps(1e-8).weight_decay(1e-4));
  const torch::Tensor x = torch::rand({16, 68, 2}) * 128, y = (torch::rand({16, 53}) - 0.8).clamp_min(0);
  for (int step = 0; step < 25; ++step) {
    loss_terms(a->forward(x), y, 1.0, 0.1)[0].backward();
    for (size_t i = 0; i < a->parameters().size(); ++i) b->parameters()[i].mutable_grad() = a->parameters()[i].grad().clone();
    fused.step();
    ref.step();
    for (size_t i = 0; i < a->parameters().size(); ++i) {
      const torch::Tensor pa = a->parameters()[i], pb = b->parameters()[i];
      // One step moves a parameter by up to lr (1e-3); the two must agree to rounding.
      EXPECT_LT((pa - pb).abs().max().item<float>(), 1e-6f) << "step " << step << " parameter " << i;
      EXPECT_EQ(pa.grad().abs().sum().item<float>(), 0.f);  // left zero for the next backward
      torch::NoGradGuard no_grad;
      pb.copy_(pa);
    }
  }
}

TEST(Trainer, ResumedRunEqualsAnUninterruptedOneAndCheckpointsPredictIdentically) {
  const fs::path data = small_dataset("resume", 600);
  const fs::path a = test::tmp_dir() / "run_whole", b = test::tmp_dir() / "run_resumed";
  fs::remove_all(a);
  fs::remove_all(b);
  TrainOptions o;
  o.data = data;
  o.quiet = true;
  o.out = a;
  const TrainReport whole = train(fast_config("full", 3), o);
  o.out = b;
  train(fast_config("full", 1), o);  // "killed" after epoch 1
  EXPECT_NE(error_of([&] { train(fast_config("full", 3), o); }).find("already holds a run"), std::string::npos);
  o.resume = true;
  const TrainReport resumed = train(fast_config("full", 3), o);
  ASSERT_EQ(whole.log.size(), 3u);
  ASSERT_EQ(resumed.log.size(), 3u);
  for (size_t e = 0; e < 3; ++e) {
    EXPECT_EQ(whole.log[e].loss, resumed.log[e].loss) << e;
    EXPECT_EQ(whole.log[e].val_loss, resumed.log[e].val_loss) << e;
  }
  EXPECT_LT(whole.log[2].loss, whole.log[0].loss);
  EXPECT_DOUBLE_EQ(whole.log[2].lr, 1e-3);  // halved only after 3 epochs
  const Model ma(a), mb(b);
  const Dataset d = read_dataset(data);
  const auto pa = ma.predict(d.landmarks.data(), d.count), pb = mb.predict(d.landmarks.data(), d.count);
  EXPECT_EQ(pa, pb);
  // The loaded best.pt is the model the run evaluated: same test figures.
  std::vector<float> test_pred;
  for (size_t i : ma.split().test) {
    test_pred.insert(test_pred.end(), pa.begin() + static_cast<std::ptrdiff_t>(i * 53),
                     pa.begin() + static_cast<std::ptrdiff_t>((i + 1) * 53));
  }
  const Evaluation e = weight_errors(d, ma.split().test, test_pred);
  EXPECT_NEAR(e.mse_all, whole.test.mse_all, 1e-9);
  const auto metrics = nlohmann::json::parse(read_file(a / "metrics.json"));
  EXPECT_NEAR(metrics["mse_all"].get<double>(), whole.test.mse_all, 1e-9);
  // Another variant cannot continue this run.
  o.out = a;
  EXPECT_NE(error_of([&] { train(fast_config("conv", 4), o); }).find("holds a 'full' run, not 'conv'"), std::string::npos);
  // A checkpoint of another variant in a run directory is refused by name.
  const fs::path c = test::tmp_dir() / "run_conv";
  fs::remove_all(c);
  o.out = c;
  o.resume = false;
  train(fast_config("conv", 1), o);
  fs::copy_file(c / "best.pt", a / "best.pt", fs::copy_options::overwrite_existing);
  EXPECT_NE(error_of([&] { Model bad(a); }).find("a checkpoint of another variant?"), std::string::npos);
}

TEST(Trainer, SplitIsByIdentityBlockAndDeterministic) {
  const Dataset d = read_dataset(small_dataset("split", 400));
  const TrainConfig c = fast_config("full", 1);
  const Split s = make_split(d, c), t = make_split(d, c);
  EXPECT_EQ(s.test, t.test);
  EXPECT_EQ(s.train.size() + s.val.size() + s.test.size(), 400u);
  std::set<uint32_t> train_ids, test_ids;
  for (size_t i : s.train) train_ids.insert(d.identity[i]);
  for (size_t i : s.test) test_ids.insert(d.identity[i]);
  for (uint32_t id : test_ids) EXPECT_EQ(train_ids.count(id), 0u) << "identity " << id << " in train and test";
  TrainConfig other = c;
  other.seed = 2;
  EXPECT_NE(make_split(d, other).test, s.test);
}

TEST(Metrics, ReprojectionIsZeroForTheTruthAndGrowsWithTheError) {
  const fs::path data = small_dataset("reproj", 60);
  const Dataset d = read_dataset(data);
  std::vector<size_t> all(d.count);
  std::iota(all.begin(), all.end(), 0);
  Evaluation exact = weight_errors(d, all, d.weights);
  EXPECT_EQ(exact.mse_all, 0.0);
  add_reprojection(exact, d, all, d.weights, test::ict(), {{48, 49, 50}});
  EXPECT_LT(exact.reprojection, 1e-8);
  std::vector<float> zeros(d.weights.size(), 0.f), half(d.weights);
  for (float& w : half) w *= 0.5f;
  Evaluation e0 = weight_errors(d, all, zeros), e1 = weight_errors(d, all, half);
  add_reprojection(e0, d, all, zeros, test::ict(), {});
  add_reprojection(e1, d, all, half, test::ict(), {});
  EXPECT_GT(e0.reprojection, e1.reprojection);
  EXPECT_GT(e1.reprojection, 0.05);
  EXPECT_NEAR(e1.mse_all, e0.mse_all / 4, 1e-9);  // half the error, a quarter of the square
}

// Landmarks of the character itself, frontal and turned, are solved back: the
// camera fit absorbs the pose.
TEST(Metrics, LeastSquaresRecoversWeightsAtAnyPose) {
  const Character& c = test::ict();
  const face::AlignmentTemplate t = face::make_template(c);
  const LeastSquaresBaseline ls(c);
  render::RenderConfig rc;
  rc.threads = 1;
  render::FaceRenderer r(c, rc);
  const size_t jaw = *c.find_target("jawOpen"), smile = *c.find_target("mouthSmileLeft"),
               brow = *c.find_target("browInnerUpRight");
  for (const render::Pose pose : {render::Pose{}, render::Pose{25, -8, 5}}) {
    std::vector<float> flat(136);
    face::write_points(face::align(r.project_landmarks({{jaw, 0.5f}, {smile, 0.7f}, {brow, 0.4f}}, pose).points, t),
                       flat.data());
    const std::vector<float> w = ls.solve(flat.data());
    // Turned, the orthographic camera's perspective error (~1-2 px) costs accuracy.
    const float slack = pose.yaw_deg == 0 ? 1.0f : 2.5f;
    EXPECT_NEAR(w[jaw], 0.5f, 0.05f * slack);
    EXPECT_NEAR(w[smile], 0.7f, 0.08f * slack);
    EXPECT_NEAR(w[brow], 0.4f, 0.1f * slack);
    float others = 0;
    for (size_t k = 0; k < w.size(); ++k) {
      EXPECT_GE(w[k], 0.f);
      EXPECT_LE(w[k], 1.f);
      if (k != jaw && k != smile && k != brow) others = std::max(others, w[k]);
    }
    EXPECT_LT(others, 0.15f) << "yaw " << pose.yaw_deg;
  }
}

TEST(Trainer, BadInputGetsOneClearLine) {
  const fs::path data = small_dataset("bad", 200);
  TrainOptions o;
  o.data = data;
  o.quiet = true;
  o.out = test::tmp_dir() / "run_bad";
  fs::remove_all(o.out);
  TrainConfig c = fast_config("full", 1);
  c.variant = "huge";
  EXPECT_NE(error_of([&] { train(c, o); }).find("unknown network variant 'huge'"), std::string::npos);
  // Another blendshape set than the regions file.
  const fs::path regions = test::tmp_dir() / "regions_missing.yaml";
  std::string text = read_file(kConfigs / "regions.yaml");
  text.erase(text.find("  jawOpen: mouth\n"), 16);
  write_file_atomic(regions, text);
  c = fast_config("full", 1);
  c.regions = regions;
  EXPECT_NE(error_of([&] { train(c, o); }).find("'jawOpen' of the data is not mapped"), std::string::npos);
  EXPECT_FALSE(fs::exists(o.out / "model.json"));
  EXPECT_NE(error_of([] { parse_train_config("epochs: 3\nbatchsize: 4\n", "t.yaml", "."); }).find("batchsize"),
            std::string::npos);
  EXPECT_NE(error_of([&] { Model m(test::tmp_dir() / "no_such_run"); }).find("no such run directory"),
            std::string::npos);
}

}  // namespace
}  // namespace fxr::train
