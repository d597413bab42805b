// The landmarks-to-weights networks, the trainer and the metrics (train/).
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>
#include <unistd.h>

#include "core/atomic_file.hpp"
#include "render/face_renderer.hpp"
#include "test_data.hpp"
#include "core/random.hpp"
#include "train/conventions.hpp"
#include "train/distributed.hpp"
#include "train/image_module.hpp"
#include "train/metrics.hpp"
#include "train/network.hpp"
#include "train/run_meta.hpp"
#include "train/trainer.hpp"
#include "retarget/pipeline.hpp"
#include "retarget/refine.hpp"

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
  c.variant = parse_variant(variant);
  c.epochs = epochs;
  c.lr = 1e-3;
  c.lr_schedule = LrSchedule::Step;  // a run of 1 epoch continues to 3 (cosine depends on the epochs)
  c.batch = 32;                      // a few hundred samples: more steps
  c.regions = kConfigs / "regions.yaml";
  return c;
}

// A detector dataset with known conventions, made from a projected one: the
// "detector" puts the jaw contour 1.5 px further right per 30 deg of yaw and
// the lips 0.8 px lower, with 0.3 px of Gaussian noise, and is aligned on
// its own points, as the detector's are.
Dataset known_conventions(const std::string& name, int count, uint64_t seed = 3) {
  Dataset d = read_dataset(small_dataset(name, count));
  const face::AlignmentTemplate t = dataset_template(d);
  Rng rng(seed);
  for (size_t i = 0; i < d.count; ++i) {
    face::Points68 p = face::align(face::points_from(&d.landmarks_projected[i * 136]), t);
    const float yaw = d.pose[i * 3] / 30.f;
    for (size_t j = 0; j < 68; ++j) {
      p[j].x() += (j < 17 ? 1.5f * yaw : 0.f) + static_cast<float>(rng.normal(0, 0.3));
      p[j].y() += (j >= 48 ? 0.8f : 0.f) + static_cast<float>(rng.normal(0, 0.3));
    }
    face::write_points(face::align(p, t), &d.landmarks[i * 136]);
  }
  d.landmark_source = "detector";
  return d;
}

torch::Tensor param(LandmarkNet& net, const std::string& name) { return net->named_parameters()[name]; }

TEST(Regions, IctMapCoversEveryTargetAndRejectsOtherBlendshapeSets) {
  const RegionMap m = ict_regions();
  EXPECT_EQ(m.regions.size(), 8u);
  EXPECT_EQ(m.target_source.size(), 53u);
  EXPECT_EQ(m.source_name(m.target_source[26]), "mouth");  // jawOpen
  std::vector<std::string> names;
  for (const auto& t : test::ict().targets) names.push_back(t.name);
  // A character lacking an ARKit shape (another character's set) uses the
  // same file; ARKit's single browInnerUp and tongueOut are mapped too.
  std::vector<std::string> fewer(names.begin() + 1, names.end());
  EXPECT_EQ(load_region_map(kConfigs / "regions.yaml", fewer).target_source.size(), 52u);
  std::vector<std::string> arkit = {"jawOpen", "browInnerUp", "tongueOut"};
  EXPECT_EQ(load_region_map(kConfigs / "regions.yaml", arkit).source_name(load_region_map(kConfigs / "regions.yaml", arkit).target_source[1]),
            "eyebrow_left");
  std::vector<std::string> more = names;
  more.push_back("myOwnShape");
  EXPECT_NE(error_of([&] { load_region_map(kConfigs / "regions.yaml", more); }).find("'myOwnShape' of the data is not mapped"),
            std::string::npos);
  EXPECT_NE(error_of([&] { parse_region_map("regions: {a: [1]}\ntargets: {jawOpen: a, jawOpn: a}", "x.yaml", {"jawOpen"}); })
                .find("targets.jawOpn: not a blendshape of the data"),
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
  const NetworkSizes z;  // 32, 32, 3, 64, 32, 256, context 128
  const int64_t k = 53, r = 8, points = 51, h = z.hidden, cx = z.context;
  const int64_t convs = r * (z.conv1 * 2 * z.kernel + z.conv1) + r * (z.conv2 * z.conv1 * z.kernel + z.conv2) +
                        z.conv2 * points * h + r * h;
  const int64_t context = 136 * cx + cx + cx * cx + cx;  // two layers from all 68 points
  const int64_t expected_none = 136 * 256 + 256 + 256 * 256 + 256 + 256 * k + k;
  const int64_t expected_conv = convs + context + (r * h + cx) * 256 + 256 + 256 * k + k;
  // Groups mouth (2 regions) and nose_area (2); heads (h + context) -> 32 -> 1.
  const int64_t expected_full = convs + context + 2 * (2 * h * h + h) + k * ((h + cx) * 32 + 32 + 32 + 1);
  const std::map<Variant, int64_t> expected{{Variant::None, expected_none}, {Variant::Conv, expected_conv},
                                            {Variant::Full, expected_full}};
  for (const auto& [v, count] : expected) {
    LandmarkNet net(v, m, z, Output::Sigmoid, 128);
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
  LandmarkNet a(Variant::Full, m, NetworkSizes{}, Output::Sigmoid, 128), b(Variant::Full, m, NetworkSizes{}, Output::Sigmoid, 128),
      c(Variant::Full, m, NetworkSizes{}, Output::Sigmoid, 128);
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
  NetworkSizes z;
  z.symmetric = false;  // one view (the symmetric mean has its own test)
  for (Variant v : {Variant::Conv, Variant::Full}) {
    LandmarkNet net(v, m, z, Output::Sigmoid, 128);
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
    // The context vector from all 68 points joins every head's input.
    const torch::Tensor flat = xn.reshape({4, 136});
    const torch::Tensor ctx = torch::leaky_relu(
        torch::leaky_relu(flat.matmul(param(net, "ctx0_w").t()) + param(net, "ctx0_b"), 0.01).matmul(param(net, "ctx1_w").t()) +
            param(net, "ctx1_b"),
        0.01);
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
      const torch::Tensor in = torch::cat({sources[static_cast<size_t>(s)], ctx}, 1);
      const torch::Tensor hid = torch::leaky_relu(in.matmul(w1) + b1, 0.01);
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

// One rank's part of a batch, normalised by the whole batch's counts: the
// parts' losses add up to the whole batch's.
TEST(Network, LossPartsAddUpToTheWholeBatch) {
  const torch::Tensor pred = torch::tensor({0.5f, 0.2f, 0.0f, 0.9f, 0.1f, 0.3f}).view({2, 3});
  const torch::Tensor truth = torch::tensor({1.0f, 0.0f, 0.0f, 0.5f, 0.0f, 0.0f}).view({2, 3});
  auto [loss, all, active] = loss_terms(pred, truth, 1.0, 0.1);
  auto [l0, a0, act0] = loss_terms_part(pred.narrow(0, 0, 1), truth.narrow(0, 0, 1), 1.0, 0.1, 6, 2);
  auto [l1, a1, act1] = loss_terms_part(pred.narrow(0, 1, 1), truth.narrow(0, 1, 1), 1.0, 0.1, 6, 2);
  EXPECT_NEAR(a0.item<double>() + a1.item<double>(), all.item<double>(), 1e-7);
  EXPECT_NEAR(act0.item<double>() + act1.item<double>(), active.item<double>(), 1e-7);
  EXPECT_NEAR(l0.item<double>() + l1.item<double>(), loss.item<double>(), 1e-7);
  EXPECT_NEAR(act0.item<double>(), 0.25 / 2, 1e-7);  // 0.25 of the batch's two active weights
}

Env env_of(std::map<std::string, std::string> vars) {
  return [vars](const std::string& name) -> std::optional<std::string> {
    const auto it = vars.find(name);
    if (it == vars.end()) return std::nullopt;
    return it->second;
  };
}

TEST(Distributed, RendezvousFromTheEnvironmentOrSlurmAndMissingVariablesNamed) {
  const Rendezvous e = rendezvous_from(env_of({{"MASTER_ADDR", "10.0.0.5"}, {"MASTER_PORT", "29500"}, {"RANK", "3"},
                                               {"WORLD_SIZE", "4"}, {"SLURM_PROCID", "0"}}));
  EXPECT_EQ(e.addr, "10.0.0.5");
  EXPECT_EQ(e.port, 29500);
  EXPECT_EQ(e.rank, 3);
  EXPECT_EQ(e.world, 4);
  EXPECT_EQ(e.source, "env");  // explicit variables win over Slurm's
  const Rendezvous s = rendezvous_from(env_of({{"SLURM_PROCID", "1"}, {"SLURM_NTASKS", "8"},
                                               {"SLURM_JOB_NODELIST", "cpu[007-012,020],gpu1"}, {"SLURM_JOB_ID", "123456"}}));
  EXPECT_EQ(s.addr, "cpu007");
  EXPECT_EQ(s.port, 20000 + 123456 % 20000);
  EXPECT_EQ(s.rank, 1);
  EXPECT_EQ(s.world, 8);
  EXPECT_EQ(rendezvous_from(env_of({{"SLURM_PROCID", "0"}, {"SLURM_NTASKS", "2"}, {"SLURM_JOB_NODELIST", "vm"},
                                    {"MASTER_ADDR", "127.0.0.1"}, {"MASTER_PORT", "4242"}}))
                .addr,
            "127.0.0.1");
  EXPECT_EQ(first_node("n1"), "n1");
  EXPECT_EQ(first_node("a[1-3]"), "a1");
  EXPECT_EQ(first_node("rack[2]-n[4-5]"), "rack2-n[4-5]");
  EXPECT_EQ(first_node("x,y[1-2]"), "x");

  auto error = [](std::map<std::string, std::string> v) { return error_of([&] { rendezvous_from(env_of(v)); }); };
  EXPECT_NE(error({}).find("no rendezvous: set MASTER_ADDR, MASTER_PORT, RANK and WORLD_SIZE"), std::string::npos);
  EXPECT_NE(error({{"RANK", "0"}, {"MASTER_ADDR", "h"}}).find("MASTER_PORT, WORLD_SIZE not set"), std::string::npos);
  EXPECT_NE(error({{"RANK", "2"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "h"}, {"MASTER_PORT", "1"}}).find("RANK='2'"),
            std::string::npos);
  EXPECT_NE(error({{"RANK", "0"}, {"WORLD_SIZE", "two"}, {"MASTER_ADDR", "h"}, {"MASTER_PORT", "1"}}).find("WORLD_SIZE='two'"),
            std::string::npos);
  EXPECT_NE(error({{"SLURM_PROCID", "0"}}).find("SLURM_NTASKS, SLURM_JOB_NODELIST not"), std::string::npos);
}

// Three ranks (threads of this process, over TCP): every rank gets the
// rank-order sum ((a + b) + c), bit for bit, on values where the order of a
// float sum shows.
TEST(Distributed, SumInRankOrderIsTheSequentialSumOnEveryRank) {
  constexpr int kWorld = 3;
  constexpr size_t kN = 1001;  // not a multiple of the ranks: a padded chunk
  auto value = [](int r, size_t i) {
    const float big[kWorld] = {1e8f, -1e8f, 1.f};
    return i % 2 ? big[r] : static_cast<float>(r + 1) * 0.1f + static_cast<float>(i) * 1e-3f;
  };
  std::vector<float> expect(kN);
  for (size_t i = 0; i < kN; ++i) expect[i] = (value(0, i) + value(1, i)) + value(2, i);
  EXPECT_NE(value(0, 1) + (value(1, 1) + value(2, 1)), expect[1]);  // the order shows
  std::vector<std::vector<float>> got(kWorld);
  std::vector<std::string> errors(kWorld);
  const int port = 21000 + static_cast<int>(::getpid() % 20000);
  std::vector<std::thread> ranks;
  for (int r = 0; r < kWorld; ++r) {
    ranks.emplace_back([&, r] {
      try {
        ProcessGroup g({"127.0.0.1", port, r, kWorld, "test"}, std::chrono::seconds(30));
        EXPECT_EQ(g.rank(), r);
        got[r].resize(kN);
        for (size_t i = 0; i < kN; ++i) got[r][i] = value(r, i);
        g.sum_in_rank_order(got[r]);
        std::string bytes = r == 1 ? std::string("from rank 1\0with a zero", 24) : "";
        g.broadcast(bytes, 1);
        if (bytes != std::string("from rank 1\0with a zero", 24)) errors[r] = "broadcast: " + bytes;
        g.barrier();
      } catch (const std::exception& e) {
        errors[r] = e.what();
      }
    });
  }
  for (auto& t : ranks) t.join();
  for (int r = 0; r < kWorld; ++r) {
    EXPECT_EQ(errors[r], "") << r;
    EXPECT_EQ(got[r], expect) << r;
  }
}

// The network can fit: 64 samples, full batch, to a small fraction of the
// loss of predicting nothing (the grouped heads see only their regions, so
// memorising 64 poses takes longer than for one MLP).
TEST(Network, OverfitsSixtyFourSamples) {
  const Dataset d = read_dataset(small_dataset("overfit", 64));
  const RegionMap m = ict_regions();
  LandmarkNet net(Variant::Full, m, NetworkSizes{}, Output::Sigmoid, 128);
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
  LandmarkNet a(Variant::Full, m, NetworkSizes{}, Output::Sigmoid, 128), b(Variant::Full, m, NetworkSizes{}, Output::Sigmoid, 128);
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
  // Stopped after model.json committed epoch 1 but before its checkpoints
  // were renamed into place, with a stage of an epoch 2 it never committed:
  // --resume settles both and goes on as if nothing had happened.
  const RunFiles files{b};
  fs::rename(files.last(), files.staged(files.last(), 1));
  fs::rename(files.best(), files.staged(files.best(), 1));
  write_file_atomic(files.staged(files.last(), 2), "half an epoch");
  o.resume = true;
  const TrainReport resumed = train(fast_config("full", 3), o);
  for (const auto& e : fs::directory_iterator(b)) EXPECT_NE(e.path().filename().string()[0], '.') << e.path();
  ASSERT_EQ(whole.log.size(), 3u);
  ASSERT_EQ(resumed.log.size(), 3u);
  for (size_t e = 0; e < 3; ++e) {
    EXPECT_EQ(whole.log[e].loss, resumed.log[e].loss) << e;
    EXPECT_EQ(whole.log[e].val_loss, resumed.log[e].val_loss) << e;
  }
  EXPECT_LT(whole.log[2].loss, whole.log[0].loss);
  EXPECT_DOUBLE_EQ(whole.log[2].lr, 1e-3);  // step schedule: halved only after 3 epochs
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
  const Metrics e = weight_errors(d, ma.split().test, test_pred);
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
  EXPECT_EQ(error_of([&] { Model bad(a); }), (a / "best.pt").string() +
            ": not the checkpoint model.json records (corrupt, or replaced since training; restore it or train again)");
  // The recorded hash keeps torch's parser from bytes that make it allocate
  // gigabytes (tests/fuzz/known): refused at once.
  fs::copy_file(kConfigs.parent_path() / "tests/fuzz/known/checkpoint/timeout-d0a4efd85e68f9ede838070e412da2bb1fc8806b",
                a / "best.pt", fs::copy_options::overwrite_existing);
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_NE(error_of([&] { Model bad(a); }).find("not the checkpoint model.json records"), std::string::npos);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
  // A run that records no hashes (an older fxr's): torch's own checks.
  fs::copy_file(c / "best.pt", a / "best.pt", fs::copy_options::overwrite_existing);
  nlohmann::json unrecorded = nlohmann::json::parse(read_file(a / "model.json"));
  ASSERT_TRUE(unrecorded.contains("checkpoints"));
  EXPECT_EQ(unrecorded["checkpoints"].size(), 2u) << "best.pt and last.pt";
  unrecorded.erase("checkpoints");
  write_file_atomic(a / "model.json", unrecorded.dump());
  EXPECT_NE(error_of([&] { Model bad(a); }).find("a checkpoint of another variant?"), std::string::npos);
  // model.json entries out of range are one line naming the file, before
  // any network is built.
  const nlohmann::json meta = nlohmann::json::parse(read_file(b / "model.json"));
  const fs::path edited = test::tmp_dir() / "run_edited";
  fs::remove_all(edited);
  fs::copy(b, edited);
  auto with = [&](const std::function<void(nlohmann::json&)>& edit) {
    nlohmann::json m = meta;
    edit(m);
    write_file_atomic(edited / "model.json", m.dump());
    return error_of([&] { Model bad(edited); });
  };
  const std::string file = (edited / "model.json").string();
  EXPECT_EQ(with([](auto& m) { m["network"]["hidden"] = 100000; }),
            file + ": network sizes (conv1, conv2, hidden, head_hidden, mlp_hidden) must be in [1, 4096]");
  EXPECT_EQ(with([](auto& m) { m["alignment"]["fit_indices"] = {0, 99}; }),
            file + ": alignment fit_indices must be a whole number in [0, 67]");
  // nlohmann would cast these to int (undefined behaviour; fuzz run_model_json).
  EXPECT_EQ(with([](auto& m) { m["alignment"]["size"] = 7.7e62; }),
            file + ": alignment size must be a whole number in [16, 4096]");
  EXPECT_EQ(with([](auto& m) { m["network"]["hidden"] = 64.5; }),
            file + ": network hidden must be a whole number in [-2147483648, 2147483647]");
  EXPECT_EQ(with([](auto& m) { m["format"] = "2"; }),
            edited.string() + ": a run of an older fxr (run format 0, this fxr reads 2); train it again");
  EXPECT_EQ(with([](auto& m) { m = nlohmann::json::array(); }), file + ": not a run's model.json (not an object)");
  EXPECT_EQ(with([](auto& m) { m["checkpoints"] = {{"best.pt", 7}}; }),
            file + ": 'checkpoints' must map checkpoint names to hashes");
  EXPECT_EQ(with([](auto& m) { m["seed"] = 7.7e62; }), file + ": seed must be a whole number >= 0");
  EXPECT_EQ(with([](auto& m) { m["landmarks"] = "dlib"; }),
            file + ": unknown landmark source 'dlib' (dataset, projected or mapped)");
  EXPECT_EQ(with([](auto&) {}), "no error");
}

// Inputs are standardised by the training split's statistics, and the last
// biases start at each target's mean (its logit for the sigmoid): with the
// last layer's weights at zero the network predicts exactly those means.
TEST(Network, InputStatisticsAndOutputBiasAtTheMean) {
  const RegionMap m = ict_regions();
  NetworkSizes z;
  z.symmetric = false;
  std::vector<float> mean(136), sd(136), wm(53);
  for (size_t c = 0; c < 136; ++c) {
    mean[c] = 60.f + 0.1f * static_cast<float>(c);
    sd[c] = 0.5f + 0.01f * static_cast<float>(c);
  }
  for (size_t t = 0; t < 53; ++t) wm[t] = 0.02f + 0.01f * static_cast<float>(t);
  for (Variant v : {Variant::None, Variant::Conv, Variant::Full}) {
    for (Output o : {Output::Sigmoid, Output::Linear}) {
      LandmarkNet net(v, m, z, o, 128);
      net->initialise(4);
      net->set_input_statistics(mean, sd);
      net->set_output_bias(wm);
      const torch::Tensor x = torch::rand({5, 68, 2}) * 128;
      const torch::Tensor expect = (x - torch::tensor(mean).view({1, 68, 2})) / torch::tensor(sd).view({1, 68, 2});
      EXPECT_LT((net->normalise(x) - expect).abs().max().item<float>(), 1e-4f);
      torch::NoGradGuard no_grad;
      for (auto& p : net->named_parameters()) {
        const std::string& n = p.key();
        if (n == "mlp2_w" || (v == Variant::Conv && n == "mlp1_w") || n.starts_with("head2_w_")) p.value().zero_();
      }
      net->eval();
      const torch::Tensor y = net->forward(x);
      EXPECT_LT((y - torch::tensor(wm).view({1, 53})).abs().max().item<float>(), 1e-5f) << variant_name(v) << " " << output_name(o);
    }
  }
  // The linear output is raw while training and clamped to [0,1] when predicting.
  LandmarkNet net(Variant::None, m, z, Output::Linear, 128);
  net->initialise(1);
  torch::NoGradGuard no_grad;
  net->named_parameters()["mlp2_b"].fill_(2.0);
  net->named_parameters()["mlp2_w"].zero_();
  const torch::Tensor x = torch::rand({3, 68, 2}) * 128;
  net->train();
  EXPECT_FLOAT_EQ(net->forward(x).min().item<float>(), 2.f);
  net->eval();
  EXPECT_FLOAT_EQ(net->forward(x).max().item<float>(), 1.f);
  EXPECT_NE(error_of([&] { net->set_input_statistics(mean, std::vector<float>(136, 0.f)); }).find("std must be > 0"),
            std::string::npos);
}

// The symmetric network answers the mirror image of a face with the mirror
// of its answer (left and right targets swapped), exactly up to rounding.
TEST(Network, SymmetricNetworkIsMirrorEquivariant) {
  const auto& mp = mirror_points();
  for (size_t j = 0; j < 68; ++j) EXPECT_EQ(mp[static_cast<size_t>(mp[j])], static_cast<int>(j)) << "an involution";
  EXPECT_EQ(mp[36], 45);
  EXPECT_EQ(mp[8], 8);
  EXPECT_EQ(mp[48], 54);
  const RegionMap m = ict_regions();
  const std::vector<int64_t> mt = mirror_targets(m.target_names);
  auto at = [&](const std::string& n) { return std::find(m.target_names.begin(), m.target_names.end(), n) - m.target_names.begin(); };
  EXPECT_EQ(mt[static_cast<size_t>(at("eyeBlinkLeft"))], at("eyeBlinkRight"));
  EXPECT_EQ(mt[static_cast<size_t>(at("mouthLeft"))], at("mouthRight"));
  EXPECT_EQ(mt[static_cast<size_t>(at("jawOpen"))], at("jawOpen"));
  // The character's template is its own mirror image (x -> 127 - x).
  const face::AlignmentTemplate t = face::make_template(test::ict());
  for (size_t j = 0; j < 68; ++j) {
    EXPECT_NEAR(t.points[j].x() + t.points[static_cast<size_t>(mp[j])].x(), 127.f, 0.5f) << j;
    EXPECT_NEAR(t.points[j].y(), t.points[static_cast<size_t>(mp[j])].y(), 0.5f) << j;
  }
  std::vector<int64_t> pts(mp.begin(), mp.end());
  for (Variant v : {Variant::None, Variant::Conv, Variant::Full}) {
    LandmarkNet net(v, m, NetworkSizes{}, Output::Linear, 128);
    net->initialise(5);
    torch::NoGradGuard no_grad;
    for (auto& p : net->parameters()) p.add_(torch::randn_like(p) * 0.05);
    net->train();  // unclamped
    const torch::Tensor x = 40 + torch::rand({6, 68, 2}) * 48;
    const torch::Tensor xm = x.index_select(1, torch::tensor(pts)) * torch::tensor({-1.f, 1.f}) + torch::tensor({127.f, 0.f});
    const torch::Tensor y = net->forward(x), ym = net->forward(xm);
    EXPECT_LT((ym - y.index_select(1, torch::tensor(mt))).abs().max().item<float>(), 1e-5f) << variant_name(v);
    EXPECT_GT((ym - y).abs().max().item<float>(), 1e-3f) << "not trivially symmetric";
  }
}

TEST(TrainConfig, TheDocumentedFileIsTheBuiltInDefaultAndBadKeysAreNamed) {
  EXPECT_EQ(settings_key(load_train_config(kConfigs / "train.yaml")), settings_key(TrainConfig{}));
  const TrainConfig paper = load_train_config(kConfigs / "train_paper.yaml");
  EXPECT_EQ(paper.batch, 16);
  EXPECT_DOUBLE_EQ(paper.lr, 5e-5);
  EXPECT_DOUBLE_EQ(paper.beta1, 0.5);
  EXPECT_EQ(paper.output, Output::Sigmoid);
  EXPECT_EQ(paper.input, InputNorm::Scaled);
  EXPECT_EQ(paper.sizes.context, 0);
  EXPECT_FALSE(paper.sizes.symmetric);
  EXPECT_DOUBLE_EQ(learning_rate(paper, 5), 5e-5 / 2);
  TrainConfig c;
  c.epochs = 20;
  EXPECT_DOUBLE_EQ(learning_rate(c, 0), c.lr);
  EXPECT_NEAR(learning_rate(c, 10), c.lr / 2, 1e-12);  // cosine
  EXPECT_NE(settings_key(c), settings_key(TrainConfig{})) << "a cosine schedule's length is part of the run";
  EXPECT_NE(error_of([] { parse_train_config("landmarks: mapped\n", "t.yaml", "."); }).find("needs the key 'conventions'"),
            std::string::npos);
  EXPECT_NE(error_of([] { parse_train_config("output: {function: tanh}\n", "t.yaml", "."); }).find("t.yaml.output.function"),
            std::string::npos);
  EXPECT_NE(error_of([] { parse_train_config("network: {contxt: 3}\n", "t.yaml", "."); }).find("unknown key 'contxt'"),
            std::string::npos);
  const TrainConfig rel = parse_train_config("landmarks: mapped\nconventions: c.json\n", "t.yaml", "/some/dir");
  EXPECT_EQ(rel.conventions, fs::path("/some/dir/c.json"));
}

TEST(Metrics, PerTargetR2AndLearnedTargets) {
  const Dataset d = read_dataset(small_dataset("r2", 300));
  std::vector<size_t> all(d.count);
  std::iota(all.begin(), all.end(), 0);
  const Metrics exact = weight_errors(d, all, d.weights);
  int varying = 0;
  for (size_t t = 0; t < d.targets; ++t) {
    if (std::isnan(exact.per_target_r2[t])) continue;
    ++varying;
    EXPECT_DOUBLE_EQ(exact.per_target_r2[t], 1.0);
  }
  EXPECT_GT(varying, 40);
  EXPECT_EQ(exact.learned, varying);
  EXPECT_DOUBLE_EQ(exact.median_r2, 1.0);
  // The samples' own mean: R2 0, nothing learned.
  std::vector<float> mean(d.weights.size());
  for (size_t t = 0; t < d.targets; ++t) {
    double m = 0;
    for (size_t i = 0; i < d.count; ++i) m += static_cast<double>(d.weights[i * d.targets + t]);
    for (size_t i = 0; i < d.count; ++i) mean[i * d.targets + t] = static_cast<float>(m / static_cast<double>(d.count));
  }
  const Metrics e = weight_errors(d, all, mean);
  EXPECT_EQ(e.learned, 0);
  EXPECT_NEAR(e.median_r2, 0.0, 1e-5);
}

TEST(Conventions, RecoversAKnownPoseDependentOffsetAndItsNoise) {
  const Dataset d = known_conventions("conv_fit", 800);
  ConventionsOptions o;
  o.pose_degree = 2;
  const Conventions c = Conventions::fit(d, o);
  const ConventionsReport& r = c.report();
  std::printf("conventions: %.3f -> %.3f px (held out %.3f -> %.3f), noise %.3f px\n", r.before_px, r.after_px,
              r.held_out_before_px, r.held_out_after_px, r.noise_px);
  EXPECT_GT(r.before_px, 0.6);
  // What is left is the 0.3 px noise (a 2D Gaussian's mean length: 0.38 px, a
  // little less after alignment absorbs some).
  EXPECT_LT(r.after_px, 0.45);
  EXPECT_GT(r.after_px, 0.25);
  EXPECT_LT(r.held_out_after_px, 0.48);
  EXPECT_GT(r.held_out, 100u);
  // The map is the offset without the noise: against the noise-free points.
  const face::AlignmentTemplate t = dataset_template(d);
  double err = 0;
  for (size_t i = 0; i < d.count; ++i) {
    float own[136], mapped[136];
    face::Points68 p = face::align(face::points_from(&d.landmarks_projected[i * 136]), t);
    face::write_points(p, own);
    const float yaw = d.pose[i * 3] / 30.f;
    for (size_t j = 0; j < 68; ++j) {
      p[j].x() += j < 17 ? 1.5f * yaw : 0.f;
      p[j].y() += j >= 48 ? 0.8f : 0.f;
    }
    const face::Points68 truth = face::align(p, t);
    c.map(own, &d.pose[i * 3], mapped);
    for (size_t j = 0; j < 68; ++j) err += static_cast<double>((face::points_from(mapped)[j] - truth[j]).norm());
  }
  EXPECT_LT(err / static_cast<double>(d.count * 68), 0.1);
  // Noise draws have the residuals' size: ~0.3 px a coordinate.
  Rng rng(9);
  double sq = 0;
  for (int k = 0; k < 400; ++k) {
    float z[136] = {};
    c.add_noise(z, 1.0, rng);
    for (float v : z) sq += static_cast<double>(v) * static_cast<double>(v);
  }
  const double rms = std::sqrt(sq / (400 * 136));
  EXPECT_GT(rms, 0.2);
  EXPECT_LT(rms, 0.37);
  // The file round-trips; another character or template is refused by hash.
  const fs::path file = test::tmp_dir() / "conventions.json";
  c.save(file);
  const Conventions back = Conventions::load(file);
  EXPECT_EQ(back.fingerprint(), c.fingerprint());
  float a[136], b[136], own[136];
  face::write_points(face::align(face::points_from(&d.landmarks_projected[0]), t), own);
  c.map(own, &d.pose[0], a);
  back.map(own, &d.pose[0], b);
  EXPECT_EQ(std::vector<float>(a, a + 136), std::vector<float>(b, b + 136));
  Dataset other = d;
  other.character = "someone.glb#fnv1a=0123456789abcdef";
  EXPECT_NE(error_of([&] { c.check_dataset(other, "x.h5"); }).find("x.h5: made with another character"), std::string::npos);
  other = d;
  other.template_points[0] += 1.f;
  EXPECT_NE(error_of([&] { c.check_dataset(other, "x.h5"); }).find("alignment template differs"), std::string::npos);
  EXPECT_NO_THROW(c.check_dataset(d, "x.h5"));
  // Bad input: no detector landmarks; not a conventions file.
  const Dataset projected = read_dataset(small_dataset("conv_fit", 800));
  EXPECT_NE(error_of([&] { Conventions::fit(projected, o); }).find("no detector landmarks"), std::string::npos);
  write_file_atomic(test::tmp_dir() / "bad_conventions.json", "{\"format\": 1}");
  EXPECT_NE(error_of([] { Conventions::load(test::tmp_dir() / "bad_conventions.json"); }).find("not a conventions file"),
            std::string::npos);
}

// A mapped run draws its inputs from the conventions file, keeps a copy of it
// and keys on its content.
TEST(Trainer, MappedLandmarksComeFromTheConventionsAndTheRunKeepsThem) {
  const fs::path conv = test::tmp_dir() / "mapped_conventions.json";
  Conventions::fit(known_conventions("mapped_calib", 600, 11), {}).save(conv);
  TrainOptions o;
  o.data = small_dataset("mapped_train", 600);
  o.quiet = true;
  o.out = test::tmp_dir() / "run_mapped";
  fs::remove_all(o.out);
  TrainConfig c = fast_config("none", 2);
  c.landmarks = LandmarkSource::Mapped;
  c.conventions = conv;
  const TrainReport r = train(c, o);
  EXPECT_LT(r.log.back().loss, r.log.front().loss);
  EXPECT_EQ(Conventions::load(o.out / "conventions.json").fingerprint(), Conventions::load(conv).fingerprint());
  const auto meta = nlohmann::json::parse(read_file(o.out / "model.json"));
  EXPECT_EQ(meta["landmarks"], "mapped");
  EXPECT_EQ(meta["input"]["mean"].size(), 136u);
  // Other noise or another conventions file: another run.
  o.resume = true;
  TrainConfig louder = c;
  louder.conventions_noise = 1.0;
  EXPECT_NE(error_of([&] { train(louder, o); }).find("trained with another config"), std::string::npos);
  const fs::path conv2 = test::tmp_dir() / "mapped_conventions2.json";
  Conventions::fit(known_conventions("mapped_calib", 600, 12), {}).save(conv2);
  TrainConfig other = c;
  other.conventions = conv2;
  EXPECT_NE(error_of([&] { train(other, o); }).find("trained with another config"), std::string::npos);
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
  Metrics exact = weight_errors(d, all, d.weights);
  EXPECT_EQ(exact.mse_all, 0.0);
  add_reprojection(exact, d, all, d.weights, test::ict(), {{48, 49, 50}});
  EXPECT_LT(exact.reprojection, 1e-8);
  std::vector<float> zeros(d.weights.size(), 0.f), half(d.weights);
  for (float& w : half) w *= 0.5f;
  Metrics e0 = weight_errors(d, all, zeros), e1 = weight_errors(d, all, half);
  add_reprojection(e0, d, all, zeros, test::ict(), {});
  add_reprojection(e1, d, all, half, test::ict(), {});
  EXPECT_GT(e0.reprojection, e1.reprojection);
  EXPECT_GT(e1.reprojection, 0.05);
  EXPECT_NEAR(e1.mse_all, e0.mse_all / 4, 1e-9);  // half the error, a quarter of the square
}

// The ICT character's exactly projected landmarks at `w` and `pose`, aligned
// on its template: 136 floats.
std::vector<float> ict_landmarks(const Weights& w, const render::Pose& pose) {
  const Character& c = test::ict();
  render::RenderConfig rc;
  rc.threads = 1;
  render::FaceRenderer r(c, rc);
  std::vector<float> flat(136);
  face::write_points(face::align(r.project_landmarks(w, pose).points, face::make_template(c)), flat.data());
  return flat;
}

// Landmarks of the character itself, frontal and turned, are solved back: the
// camera fit absorbs the pose.
TEST(Metrics, LeastSquaresRecoversWeightsAtAnyPose) {
  const Character& c = test::ict();
  const LeastSquaresBaseline ls(c);
  const size_t jaw = *c.find_target("jawOpen"), smile = *c.find_target("mouthSmileLeft"),
               brow = *c.find_target("browInnerUpRight");
  for (const render::Pose pose : {render::Pose{}, render::Pose{25, -8, 5}}) {
    const std::vector<float> flat = ict_landmarks({{jaw, 0.5f}, {smile, 0.7f}, {brow, 0.4f}}, pose);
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

// The MAP fit (FitPrior): started from a shrunk reading it recovers the
// landmarks' size; a strong pull keeps the prior; a target the landmarks do
// not see (eyeLookIn moves no fitted point much) keeps the prior's value.
TEST(Metrics, PriorFitRestoresSizeAndKeepsWhatLandmarksDoNotSee) {
  const Character& c = test::ict();
  const LeastSquaresBaseline ls(c);
  const size_t jaw = *c.find_target("jawOpen"), smile = *c.find_target("mouthSmileLeft"),
               look = *c.find_target("eyeLookInLeft");
  const std::vector<float> flat = ict_landmarks({{jaw, 0.6f}, {smile, 0.8f}}, render::Pose{});
  std::vector<float> shrunk(ls.targets(), 0.0f);
  shrunk[jaw] = 0.2f;
  shrunk[smile] = 0.25f;
  shrunk[look] = 0.4f;
  FitPrior weak;
  weak.weights = shrunk.data();
  weak.strength = 1;
  weak.sparsity = 0;
  const std::vector<float> w = ls.solve(flat.data(), weak);
  // Most of the way from the shrunk reading to the truth (near-collinear
  // targets share a little of it).
  EXPECT_LT(std::abs(w[jaw] - 0.6f), 0.3f * (0.6f - 0.2f)) << w[jaw];
  EXPECT_LT(std::abs(w[smile] - 0.8f), 0.3f * (0.8f - 0.25f)) << w[smile];
  EXPECT_GT(w[look], 0.2f);  // barely seen: stays near the prior, not the L1's 0
  FitPrior strong = weak;
  strong.strength = 1e7;
  const std::vector<float> kept = ls.solve(flat.data(), strong);
  for (size_t k = 0; k < kept.size(); ++k) EXPECT_NEAR(kept[k], shrunk[k], 1e-3) << c.targets[k].name;
  // Between the two, the jaw lands between the prior and the landmarks' size.
  FitPrior mid = weak;
  mid.strength = 300;
  const std::vector<float> between = ls.solve(flat.data(), mid);
  EXPECT_GT(between[jaw], 0.25f);
  EXPECT_LT(between[jaw], w[jaw]);
  // project() at the true weights lands on the landmarks (inner points).
  std::vector<float> truth(ls.targets(), 0.0f);
  truth[jaw] = 0.6f;
  truth[smile] = 0.8f;
  const std::vector<float> back = ls.project(flat.data(), truth.data());
  double err = 0;
  for (size_t i = 34; i < 136; ++i) err = std::max(err, static_cast<double>(std::abs(back[i] - flat[i])));
  EXPECT_LT(err, 1.0);  // px of the 128 frame: the orthographic camera's error
}

// With identity modes the fit reads another person's face as that face,
// not as expression: a face of another identity at rest reads quiet where the
// character's own face read it as shapes, and that face's smile keeps its size.
TEST(Metrics, IdentityModesTakeTheFacesShape) {
  const Character& c = test::ict();
  ASSERT_GE(c.identity_modes.size(), 30u);
  const LeastSquaresBaseline ls(c, true, c.identity_modes.size());
  std::vector<double> person(c.identity_modes.size(), 0.0);
  for (size_t i = 0; i < 30; ++i) person[i] = 1.5 * std::sin(1.7 * static_cast<double>(i) + 0.5);
  render::RenderConfig rc;
  rc.threads = 1;
  render::FaceRenderer r(c, rc);
  r.set_face(identity_face(c, person));
  const face::AlignmentTemplate t = face::make_template(c);
  auto landmarks = [&](const Weights& w) {
    std::vector<float> flat(136);
    face::write_points(face::align(r.project_landmarks(w, render::Pose{10, -5, 0}).points, t), flat.data());
    return flat;
  };
  const size_t smile = *c.find_target("mouthSmileLeft"), jaw = *c.find_target("jawOpen");
  const std::vector<float> none(ls.targets(), 0.0f);
  FitPrior own;  // the refinement's pull and L1, the character's own face
  own.weights = none.data();
  own.strength = 30;
  own.sparsity = 12;
  FitPrior shaped = own;
  shaped.identity_strength = 1;
  const std::vector<float> rest = landmarks({});
  const std::vector<float> w_own = ls.solve(rest.data(), own), w_shaped = ls.solve(rest.data(), shaped);
  const float loud = *std::max_element(w_own.begin(), w_own.end()),
              quiet = *std::max_element(w_shaped.begin(), w_shaped.end());
  EXPECT_GT(loud, 0.1f) << "the other face read as expression";
  EXPECT_LT(quiet, 0.5f * loud);
  // A smile on that face, from a reading at a third of its size.
  std::vector<float> shrunk(ls.targets(), 0.0f);
  shrunk[smile] = 0.2f;
  shrunk[jaw] = 0.1f;
  own.weights = shaped.weights = shrunk.data();
  const std::vector<float> smiling = landmarks({{smile, 0.6f}, {jaw, 0.3f}});
  const std::vector<float> w = ls.solve(smiling.data(), shaped), w_plain = ls.solve(smiling.data(), own);
  std::printf("identity: rest's largest weight %.3f (own face %.3f); smile 0.6 read %.3f (own face %.3f) from 0.2\n",
              static_cast<double>(quiet), static_cast<double>(loud), static_cast<double>(w[smile]),
              static_cast<double>(w_plain[smile]));
  EXPECT_GT(w[smile], 0.2f + 0.5f * (0.6f - 0.2f));  // over half way from the reading to the truth
  EXPECT_LT(w[smile], 0.7f);
  // More modes than the character has is an error.
  EXPECT_THROW(LeastSquaresBaseline(c, true, c.identity_modes.size() + 1), Error);
}

// retarget's refinement on an "actor" whose face differs from the
// character's at rest (mouth 3 px wider, outer upper lip 2 px higher: identity)
// seen through known detector conventions, read by a "network" at 40% of the
// truth. After the quiet frames it reads the resting face quietly (a photo,
// read alone, takes the identity for expression), and a smile at most of its
// size.
TEST(Refine, LearnsTheActorsNeutralAndRestoresTheSize) {
  const Character& c = test::ict();
  const Dataset calib = known_conventions("refine_calib", 600, 5);
  const Conventions conv = Conventions::fit(calib, {});
  const face::AlignmentTemplate t = dataset_template(calib);
  std::vector<std::string> names;
  for (const auto& target : c.targets) names.push_back(target.name);
  render::RenderConfig rc;
  rc.threads = 1;
  render::FaceRenderer r(c, rc);
  const size_t jaw = *c.find_target("jawOpen"), smile = *c.find_target("mouthSmileRight");
  // The actor's frame as the detector sees it: the character's projected
  // points with the actor's identity, mapped into the detector's conventions.
  auto frame = [&](float jaw_w, float smile_w) {
    Weights w;
    if (jaw_w > 0) w.push_back({jaw, jaw_w});
    if (smile_w > 0) w.push_back({smile, smile_w});
    face::Points68 p = face::align(r.project_landmarks(w, render::Pose{}).points, t);
    p[48].x() -= 1.5f;
    p[54].x() += 1.5f;
    for (size_t j : {49u, 50u, 51u, 52u, 53u}) p[j].y() -= 2.0f;  // a fuller upper lip; the inner lips closed
    float flat[136], out[136];
    face::write_points(p, flat);
    const float pose[3] = {0, 0, 0};
    conv.map(flat, pose, out);
    return std::vector<float>(out, out + 136);
  };
  auto network = [&](float jaw_w, float smile_w) {
    std::vector<float> w(names.size(), 0.0f);
    w[jaw] = 0.4f * jaw_w;
    w[smile] = 0.4f * smile_w;
    return w;
  };
  auto top5 = [](std::vector<float> w) {
    std::sort(w.begin(), w.end(), std::greater<>());
    return (w[0] + w[1] + w[2] + w[3] + w[4]) / 5;
  };
  retarget::Refiner video(c, names, conv, {}), photo(c, names, conv, {});
  const std::vector<float> rest = frame(0, 0);
  std::vector<float> alone = network(0, 0);
  photo.refine(rest.data(), {}, alone, false);
  for (int i = 0; i < 60; ++i) {
    std::vector<float> w = network(0, 0);
    video.refine(rest.data(), {}, w, true);
  }
  EXPECT_EQ(video.quiet_frames(), 60u);
  std::vector<float> quiet = network(0, 0);
  video.refine(rest.data(), {}, quiet, true);
  std::printf("refine: rest top-5 %.3f after 60 quiet frames, %.3f read alone\n", static_cast<double>(top5(quiet)),
              static_cast<double>(top5(alone)));
  EXPECT_LT(top5(quiet), 0.02f);
  EXPECT_GT(top5(alone), 2 * top5(quiet) + 0.01f);
  // A smile: most of its size back. An open jaw: jawOpen held at the
  // network's reading (the network sees the whole jaw contour).
  const std::vector<float> smiling = frame(0, 0.8f);
  std::vector<float> w = network(0, 0.8f);
  video.refine(smiling.data(), {}, w, true);
  std::vector<float> open = network(0.6f, 0);
  video.refine(frame(0.6f, 0).data(), {}, open, true);
  std::printf("refine: smile %.3f (truth 0.8, network 0.32); jaw %.3f (network 0.24)\n", static_cast<double>(w[smile]),
              static_cast<double>(open[jaw]));
  EXPECT_GT(w[smile], 0.32f + 0.5f * 0.48f);
  EXPECT_NEAR(open[jaw], 0.24f, 1e-4f);
  // The open jaw is no quiet frame; the closed-lip smile the network reads at
  // 0.32 is (below quiet_max), as a resting face's weak readings are.
  EXPECT_EQ(video.quiet_frames(), 62u);
  // The actor's resting reading: a network that reads this face at rest as
  // jawOpen 0.1 and eyeSquintLeft 0.12 (held targets the fit does not move)
  // reads it near 0 once the quiet frames are learnt, a wide-open jaw keeps
  // its size ((w - rest) / (1 - rest)), and the eye modules' own targets are
  // left alone.
  const size_t squint = *c.find_target("eyeSquintLeft"), blink = *c.find_target("eyeBlinkLeft");
  auto resting = [&] {
    std::vector<float> n = network(0, 0);
    n[jaw] = 0.1f;
    n[squint] = 0.12f;
    n[blink] = 0.05f;
    return n;
  };
  retarget::RefineOptions plain;
  plain.rest_offset = false;
  retarget::Refiner offset(c, names, conv, {}), kept(c, names, conv, plain);
  std::vector<float> a, b;
  for (int i = 0; i < 200; ++i) {
    a = resting();
    b = resting();
    offset.refine(rest.data(), {}, a, true);
    kept.refine(rest.data(), {}, b, true);
  }
  const double rest_jaw = 0.1 * 200 / (200 + 25);  // the mean shrunk by prior_frames
  EXPECT_NEAR(a[jaw], (0.1 - rest_jaw) / (1 - rest_jaw), 1e-4);
  EXPECT_LT(a[squint], 0.02f);
  EXPECT_FLOAT_EQ(a[blink], 0.05f);
  EXPECT_NEAR(b[jaw], 0.1f, 1e-4f);
  EXPECT_NEAR(b[squint], 0.12f, 1e-4f);
  std::vector<float> wide = network(0.8f, 0);
  wide[jaw] = 0.82f;
  offset.refine(frame(0.8f, 0).data(), {}, wide, true);
  EXPECT_NEAR(wide[jaw], (0.82 - rest_jaw) / (1 - rest_jaw), 1e-4);
  // A target an image module gives is held: the fit keeps the module's
  // reading where it would have raised the network's (the smile above), and
  // leaves its resting reading to the module's own offset, while the
  // refinement's offset still takes jawOpen's off. A module that reads this
  // resting face high (a moustache as a raised lip) does not keep its frames
  // from being quiet: they are judged on the network's own targets.
  retarget::Refiner given(c, names, conv, {}, {"mouthSmileRight"});
  for (int i = 0; i < 200; ++i) {
    a = resting();
    a[smile] = 0.75f;
    given.refine(rest.data(), {}, a, true);
  }
  EXPECT_EQ(given.quiet_frames(), 200u);
  EXPECT_NEAR(a[smile], 0.75f, 1e-4f);
  EXPECT_NEAR(a[jaw], (0.1 - rest_jaw) / (1 - rest_jaw), 1e-4);
  std::vector<float> module_smile = network(0, 0.8f);
  given.refine(smiling.data(), {}, module_smile, true);
  EXPECT_NEAR(module_smile[smile], 0.32f, 1e-4f);
  EXPECT_NE(error_of([&] { retarget::Refiner(c, names, conv, {0.0, 5, 0.15, 0.3, 0.03, 25}); }).find("--refine-strength"),
            std::string::npos);
}

// ICT's mouthClose seals an open jaw's lips. The fold reads a jawOpen sealed
// by it as the smaller jawOpen alone that parts the inner lips as far: on
// the character's projected points the lip gap stays, the chin rises, and a
// model without mouthClose is left as it is.
TEST(Refine, MouthCloseFoldKeepsTheLipGapWithTheSmallerJaw) {
  const Character& c = test::ict();
  std::vector<std::string> names;
  for (const auto& target : c.targets) names.push_back(target.name);
  const auto fold = retarget::MouthCloseFold::make(c, names);
  ASSERT_TRUE(fold.has_value());
  // ICT's mouthClose undoes more of the gap than the same jawOpen opens.
  EXPECT_GT(fold->close_per_jaw(), 1.0);
  EXPECT_LT(fold->close_per_jaw(), 2.0);
  const size_t jaw = *c.find_target("jawOpen"), close = *c.find_target("mouthClose");
  const size_t smile = *c.find_target("mouthSmileLeft");
  std::vector<float> w(names.size(), 0.0f);
  w[jaw] = 0.8f;
  w[close] = 0.3f;
  w[smile] = 0.5f;
  std::vector<float> folded = w;
  fold->apply(folded);
  EXPECT_FLOAT_EQ(folded[close], 0.0f);
  EXPECT_NEAR(folded[jaw], 0.8 - fold->close_per_jaw() * 0.3, 1e-6);
  EXPECT_FLOAT_EQ(folded[smile], 0.5f);  // nothing else moves
  render::RenderConfig rc;
  rc.threads = 1;
  render::FaceRenderer r(c, rc);
  auto points = [&](const std::vector<float>& v) {
    return r.project_landmarks(sparse_weights(v.data(), v.size()), render::Pose{}).points;
  };
  const face::Points68 before = points(w), after = points(folded), rest = points(std::vector<float>(names.size(), 0));
  const double gap = retarget::lip_gap(before), gap0 = retarget::lip_gap(rest);
  std::printf("fold: jaw 0.8 + close 0.3 -> jaw %.3f; lip gap %.4f -> %.4f (rest %.4f); chin y %.1f -> %.1f px\n",
              static_cast<double>(folded[jaw]), gap, retarget::lip_gap(after), gap0,
              static_cast<double>(before[8].y()), static_cast<double>(after[8].y()));
  EXPECT_GT(gap, gap0 + 0.05);  // the lips are parted
  EXPECT_NEAR(retarget::lip_gap(after), gap, 0.05 * (gap - gap0));
  EXPECT_LT(after[8].y(), before[8].y() - 2.0f);  // the chin higher in the image
  // A sealed jaw smaller than the seal's share: closed lips, no jaw.
  std::vector<float> shut(names.size(), 0.0f);
  shut[jaw] = 0.2f;
  shut[close] = 0.3f;
  fold->apply(shut);
  EXPECT_FLOAT_EQ(shut[jaw], 0.0f);
  EXPECT_FLOAT_EQ(shut[close], 0.0f);
  std::vector<std::string> without = names;
  without.erase(without.begin() + static_cast<std::ptrdiff_t>(close));
  EXPECT_FALSE(retarget::MouthCloseFold::make(c, without).has_value());
}

TEST(Trainer, BadInputGetsOneClearLine) {
  const fs::path data = small_dataset("bad", 200);
  TrainOptions o;
  o.data = data;
  o.quiet = true;
  o.out = test::tmp_dir() / "run_bad";
  fs::remove_all(o.out);
  EXPECT_NE(error_of([] { parse_train_config("variant: huge\n", "t.yaml", "."); }).find("t.yaml.variant: unknown network variant 'huge'"),
            std::string::npos);
  TrainConfig c;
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


// A module of two members reads the mean of what each reads alone, through
// the file retarget loads (OpenCV dnn), and one member's file keeps the
// single network's names.
TEST(ImageModule, MembersReadTheirMean) {
  const ModuleSpec& spec = module_spec("sneer");
  const int size = 16, width = 2;
  Rng rng(7, 0);
  auto member = [&] {
    // conv w, b x 4 (1 -> 2 -> 4 -> 8 -> 8 channels), fc1 (64 x 8*1*1), fc2 (2 x 64)
    const std::vector<size_t> sizes{2 * 1 * 9, 2, 4 * 2 * 9, 4, 8 * 4 * 9, 8, 8 * 8 * 9, 8, 64 * 8, 64, 2 * 64, 2};
    std::vector<std::vector<float>> a;
    for (size_t n : sizes) {
      a.emplace_back(n);
      for (float& v : a.back()) v = static_cast<float>(rng.normal() * 0.5);
    }
    return a;
  };
  const auto m1 = member(), m2 = member();
  const fs::path dir = test::tmp_dir() / "members";
  fs::create_directories(dir);
  auto load = [&](const std::string& name, const std::vector<std::vector<std::vector<float>>>& members) {
    const std::string bytes = module_onnx_bytes(spec, size, width, members, {{"character", "c"}});
    write_file_atomic(dir / name, bytes);
    return std::pair{ImageModule(dir / name, "sneer", "c", ""), bytes};
  };
  const auto [one, one_bytes] = load("one.onnx", {m1});
  const auto [two, two_bytes] = load("two.onnx", {m2});
  const auto [both, both_bytes] = load("both.onnx", {m1, m2});
  EXPECT_EQ(one_bytes.find("m2_conv1_w"), std::string::npos);
  EXPECT_NE(both_bytes.find("m2_conv1_w"), std::string::npos);
  std::vector<float> x(3 * size * size);
  for (float& v : x) v = static_cast<float>(rng.normal());
  const std::vector<float> a = one.forward(x.data(), 3), b = two.forward(x.data(), 3), ab = both.forward(x.data(), 3);
  ASSERT_EQ(ab.size(), 6u);
  double spread = 0;
  for (size_t i = 0; i < ab.size(); ++i) {
    EXPECT_NEAR(ab[i], 0.5f * (a[i] + b[i]), 1e-6f) << i;
    spread = std::max(spread, double(std::abs(a[i] - b[i])));
  }
  EXPECT_GT(spread, 0.05);  // the members differ, so the mean is not either
  EXPECT_NE(error_of([&] { module_onnx_bytes(spec, size, width, {}, {}); }).find("no members"), std::string::npos);
}

}  // namespace
}  // namespace fxr::train
