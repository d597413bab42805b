#include "core/landmarks.hpp"
#include "train/network.hpp"

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "core/random.hpp"

namespace fxr::train {
namespace {


torch::Tensor leaky(const torch::Tensor& x) { return torch::leaky_relu(x, kLeakySlope); }

// prefix + name, appended (GCC 12 warns falsely on "literal" + string).
std::string joined(const char* prefix, const std::string& name) {
  std::string s(prefix);
  s += name;
  return s;
}

torch::Tensor index_tensor(const std::vector<int64_t>& v) {
  return torch::tensor(v, torch::dtype(torch::kLong));
}

// x [N,in] @ w[out,in]^T + b
torch::Tensor linear(const torch::Tensor& x, const torch::Tensor& w, const torch::Tensor& b) {
  return torch::addmm(b, x, w.t());
}

// Fills the 1D tensor `t` with U(-a, a), a from Xavier's fans.
void xavier(torch::Tensor& t, Rng& rng, double fan_in, double fan_out) {
  const double a = std::sqrt(6.0 / (fan_in + fan_out));
  auto acc = t.accessor<float, 1>();
  for (int64_t i = 0; i < acc.size(0); ++i) acc[i] = static_cast<float>(rng.uniform(-a, a));
}

}  // namespace

std::vector<int64_t> mirror_targets(const std::vector<std::string>& names) {
  std::vector<int64_t> out;
  for (size_t t = 0; t < names.size(); ++t) {
    const std::string& n = names[t];
    std::string partner = n;
    if (n.ends_with("Left")) partner = n.substr(0, n.size() - 4) + "Right";
    if (n.ends_with("Right")) partner = n.substr(0, n.size() - 5) + "Left";
    const auto it = std::find(names.begin(), names.end(), partner);
    out.push_back(it == names.end() ? static_cast<int64_t>(t) : it - names.begin());
  }
  return out;
}

torch::Tensor LandmarkNetImpl::add(const std::string& name, std::vector<int64_t> shape) {
  return register_parameter(name, torch::zeros(shape));
}

LandmarkNetImpl::LandmarkNetImpl(Variant variant, const RegionMap& regions, const NetworkSizes& sizes, Output output,
                                 int align_size)
    : variant_(variant), output_(output), regions_(regions), sizes_(sizes),
      k_(static_cast<int64_t>(regions.target_names.size())) {
  if (sizes.kernel % 2 == 0) throw Error("network: conv kernel must be odd (same-length padding)");
  const float half = 0.5f * static_cast<float>(align_size);
  input_mean_ = register_buffer("input_mean", torch::full({1, 68, 2}, half));
  input_scale_ = register_buffer("input_scale", torch::full({1, 68, 2}, 1.f / half));
  if (sizes.symmetric) {
    const auto& mp = mirror_points();
    mirror_points_ = register_buffer("mirror_points", index_tensor(std::vector<int64_t>(mp.begin(), mp.end())));
    mirror_sign_ = register_buffer("mirror_sign", torch::tensor({-1.f, 1.f}).view({1, 1, 2}));
    mirror_offset_ = register_buffer("mirror_offset", torch::tensor({static_cast<float>(align_size - 1), 0.f}).view({1, 1, 2}));
    mirror_targets_ = register_buffer("mirror_targets", index_tensor(mirror_targets(regions.target_names)));
  }
  const int64_t m = sizes.mlp_hidden, h = sizes.hidden;
  if (variant == Variant::None) {
    mlp_w_ = {add("mlp0_w", {m, kLandmarkFloats}), add("mlp1_w", {m, m}), add("mlp2_w", {k_, m})};
    mlp_b_ = {add("mlp0_b", {m}), add("mlp1_b", {m}), add("mlp2_b", {k_})};
    return;
  }
  r_ = static_cast<int64_t>(regions.regions.size());
  l_ = static_cast<int64_t>(regions.max_region_points());
  const int64_t c1 = sizes.conv1, c2 = sizes.conv2, kw = sizes.kernel, pad = kw / 2;
  // The first conv's windows, gathered straight from the landmarks: region r,
  // position l, tap j reads point l + j - pad of the region, or point 68 (a
  // zero appended to the input) past the region's ends. The landmarks need no
  // gradient, so this costs no backward, unlike libtorch's conv.
  std::vector<int64_t> taps;
  std::vector<float> mask;
  for (const auto& reg : regions.regions) {
    const auto len = static_cast<int64_t>(reg.points.size());
    for (int64_t l = 0; l < l_; ++l) {
      mask.push_back(l < len ? 1.f : 0.f);
      for (int64_t j = 0; j < kw; ++j) {
        const int64_t q = l + j - pad;
        taps.push_back(l < len && q >= 0 && q < len ? reg.points[static_cast<size_t>(q)] : 68);
      }
    }
  }
  tap_index_ = register_buffer("tap_index", index_tensor(taps));
  // [1,R,1,L]: broadcasts over batch and channels of the [N,R,C,L] conv layout.
  conv_mask_ = register_buffer("conv_mask", torch::tensor(mask).view({1, r_, 1, l_}));
  // conv1 as a batched matmul over regions, rows (tap, coordinate); conv2 a
  // grouped conv (group = region).
  conv1_w_ = add("conv1_w", {r_, kw * 2, c1});
  conv1_b_ = add("conv1_b", {r_, 1, c1});
  conv2_w_ = add("conv2_w", {r_ * c2, c1, kw});
  conv2_b_ = add("conv2_b", {r_ * c2});
  region_w_ = add("region_w", {r_, c2 * l_, h});  // rows (channel, position); padded positions stay zero
  region_b_ = add("region_b", {r_, 1, h});
  const int64_t cx = sizes.context;
  if (cx > 0) {
    ctx_w0_ = add("ctx0_w", {cx, kLandmarkFloats});
    ctx_b0_ = add("ctx0_b", {cx});
    ctx_w1_ = add("ctx1_w", {cx, cx});
    ctx_b1_ = add("ctx1_b", {cx});
  }
  if (variant == Variant::Conv) {
    mlp_w_ = {add("mlp0_w", {m, r_ * h + cx}), add("mlp1_w", {k_, m})};
    mlp_b_ = {add("mlp0_b", {m}), add("mlp1_b", {k_})};
    return;
  }
  g_ = static_cast<int64_t>(regions.groups.size());
  gr_ = static_cast<int64_t>(std::max<size_t>(1, regions.max_group_regions()));
  std::vector<int64_t> gidx;
  std::vector<float> gmask;
  for (const auto& grp : regions.groups) {
    for (int64_t j = 0; j < gr_; ++j) {
      const bool real = j < static_cast<int64_t>(grp.regions.size());
      gidx.push_back(real ? grp.regions[static_cast<size_t>(j)] : 0);
      gmask.push_back(real ? 1.f : 0.f);
    }
  }
  if (g_ > 0) {
    group_index_ = register_buffer("group_index", index_tensor(gidx));
    group_mask_ = register_buffer("group_mask", torch::tensor(gmask).view({g_, gr_, 1, 1}));
    group_w_ = add("group_w", {g_, gr_ * h, h});
    group_b_ = add("group_b", {g_, 1, h});
  }
  // Heads, stacked per source: the targets read from one region or group
  // share its vector, so their first layers are one matmul [H, K_s*hh].
  // (libtorch's CPU bmm runs one gemm call per batch entry, forward and
  // twice backward: 53 entries cost more than the rest of the network.)
  const int64_t hh = sizes.head_hidden;
  std::vector<int64_t> order;  // targets in source order -> original index
  for (int s = 0; s < static_cast<int>(regions.sources()); ++s) {
    Heads hd;
    hd.source = s;
    for (size_t t = 0; t < regions.target_source.size(); ++t) {
      if (regions.target_source[t] == s) hd.targets.push_back(static_cast<int64_t>(t));
    }
    if (hd.targets.empty()) continue;
    const auto ks = static_cast<int64_t>(hd.targets.size());
    const std::string name = regions.source_name(s);
    hd.w1 = add(joined("head1_w_", name), {h + cx, ks * hh});  // rows: the source's vector, then the context
    hd.b1 = add(joined("head1_b_", name), {ks * hh});
    hd.w2 = add(joined("head2_w_", name), {ks, hh});
    hd.b2 = add(joined("head2_b_", name), {ks});
    order.insert(order.end(), hd.targets.begin(), hd.targets.end());
    heads_.push_back(std::move(hd));
  }
  std::vector<int64_t> inverse(order.size());
  for (size_t i = 0; i < order.size(); ++i) inverse[static_cast<size_t>(order[i])] = static_cast<int64_t>(i);
  unsort_ = register_buffer("unsort", index_tensor(inverse));
}

torch::Tensor LandmarkNetImpl::normalise(const torch::Tensor& landmarks) const {
  return (landmarks - input_mean_) * input_scale_;
}

void LandmarkNetImpl::set_input_statistics(const std::vector<float>& mean, const std::vector<float>& std) {
  if (mean.size() != kLandmarkFloats || std.size() != kLandmarkFloats) throw Error("network: input statistics must be 136 values each");
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < kLandmarkFloats; ++i) {
    if (!(std[i] > 0) || !std::isfinite(mean[i])) throw Error("network: input std must be > 0 and the mean finite");
    input_mean_.view({-1})[static_cast<int64_t>(i)] = mean[i];
    input_scale_.view({-1})[static_cast<int64_t>(i)] = 1.f / std[i];
  }
}

// The bias of target t in the last layer, and its index there.
torch::Tensor& LandmarkNetImpl::last_bias(int64_t target, int64_t& index) {
  if (variant_ != Variant::Full) {
    index = target;
    return mlp_b_.back();
  }
  for (Heads& hd : heads_) {
    for (size_t j = 0; j < hd.targets.size(); ++j) {
      if (hd.targets[j] == target) {
        index = static_cast<int64_t>(j);
        return hd.b2;
      }
    }
  }
  throw Error("network: target without a head");
}

void LandmarkNetImpl::set_output_bias(const std::vector<float>& mean) {
  if (static_cast<int64_t>(mean.size()) != k_) throw Error("network: one mean weight per target expected");
  torch::NoGradGuard no_grad;
  for (int64_t t = 0; t < k_; ++t) {
    const double m = std::clamp(static_cast<double>(mean[static_cast<size_t>(t)]), 1e-3, 1 - 1e-3);
    int64_t j = 0;
    torch::Tensor& b = last_bias(t, j);
    b[j] = static_cast<float>(output_ == Output::Sigmoid ? std::log(m / (1 - m)) : m);
  }
}

torch::Tensor LandmarkNetImpl::regions_rnh(const torch::Tensor& x) const {
  const int64_t n = x.size(0), c1 = sizes_.conv1, c2 = sizes_.conv2, pad = sizes_.kernel / 2;
  // [N,69,2] -> windows [R, N*L, k*2] -> conv1 [R,N*L,C1] -> [N,R*C1,L], padding zeroed.
  const torch::Tensor padded = torch::cat({x, torch::zeros({n, 1, 2}, x.options())}, 1);
  const torch::Tensor windows = padded.index_select(1, tap_index_).view({n, r_, l_ * sizes_.kernel * 2});
  torch::Tensor t = torch::baddbmm(conv1_b_, windows.transpose(0, 1).reshape({r_, n * l_, sizes_.kernel * 2}), conv1_w_);
  t = leaky(t).view({r_, n, l_, c1}).permute({1, 0, 3, 2}) * conv_mask_;  // [N,R,C1,L]
  t = t.reshape({n, r_ * c1, l_});
  t = leaky(torch::conv1d(t, conv2_w_, conv2_b_, 1, pad, 1, r_));
  t = (t.view({n, r_, c2, l_}) * conv_mask_).view({n, r_, c2 * l_}).transpose(0, 1);  // [R,N,C2*L]
  return leaky(torch::baddbmm(region_b_, t, region_w_));                            // [R,N,H]
}

torch::Tensor LandmarkNetImpl::groups_gnh(const torch::Tensor& rv) const {
  const int64_t n = rv.size(1), h = sizes_.hidden;
  const torch::Tensor t = rv.index_select(0, group_index_).view({g_, gr_, n, h}) * group_mask_;
  return leaky(torch::baddbmm(group_b_, t.permute({0, 2, 1, 3}).reshape({g_, n, gr_ * h}), group_w_));  // [G,N,H]
}

torch::Tensor LandmarkNetImpl::region_features(const torch::Tensor& normalised) const {
  return regions_rnh(normalised).permute({1, 0, 2});
}

torch::Tensor LandmarkNetImpl::forward(const torch::Tensor& landmarks) {
  const torch::Tensor z = logits(landmarks);
  if (output_ == Output::Sigmoid) return torch::sigmoid(z);
  return is_training() ? z : z.clamp(0.0, 1.0);
}

torch::Tensor LandmarkNetImpl::logits(const torch::Tensor& landmarks) {
  if (landmarks.dim() != 3 || landmarks.size(1) != 68 || landmarks.size(2) != 2) {
    throw Error("network: landmarks must be [N,68,2]");
  }
  if (!sizes_.symmetric) return body(landmarks);
  // Both views in one batch; the mirror's outputs back in the face's order.
  const int64_t n = landmarks.size(0);
  const torch::Tensor mirrored = landmarks.index_select(1, mirror_points_) * mirror_sign_ + mirror_offset_;
  const torch::Tensor z = body(torch::cat({landmarks, mirrored}, 0));
  return 0.5 * (z.narrow(0, 0, n) + z.narrow(0, n, n).index_select(1, mirror_targets_));
}

torch::Tensor LandmarkNetImpl::context(const torch::Tensor& x) const {
  const torch::Tensor t = leaky(linear(x.reshape({x.size(0), kLandmarkFloats}), ctx_w0_, ctx_b0_));
  return leaky(linear(t, ctx_w1_, ctx_b1_));
}

torch::Tensor LandmarkNetImpl::body(const torch::Tensor& landmarks) {
  const torch::Tensor x = normalise(landmarks);
  const int64_t n = x.size(0);
  if (variant_ == Variant::None) {
    torch::Tensor t = x.reshape({n, kLandmarkFloats});
    t = leaky(linear(t, mlp_w_[0], mlp_b_[0]));
    t = leaky(linear(t, mlp_w_[1], mlp_b_[1]));
    return linear(t, mlp_w_[2], mlp_b_[2]);
  }
  const torch::Tensor rv = regions_rnh(x);
  const torch::Tensor cv = sizes_.context > 0 ? context(x) : torch::Tensor();
  if (variant_ == Variant::Conv) {
    torch::Tensor t = rv.permute({1, 0, 2}).reshape({n, -1});
    if (cv.defined()) t = torch::cat({t, cv}, 1);
    t = leaky(linear(t, mlp_w_[0], mlp_b_[0]));
    return linear(t, mlp_w_[1], mlp_b_[1]);
  }
  const torch::Tensor gv = g_ > 0 ? groups_gnh(rv) : torch::Tensor();
  std::vector<torch::Tensor> outs;
  for (const Heads& hd : heads_) {
    const auto s = static_cast<int64_t>(hd.source);
    torch::Tensor src = s < r_ ? rv[s] : gv[s - r_];  // [N,H]
    if (cv.defined()) src = torch::cat({src, cv}, 1);    // [N,H+C]
    const auto ks = static_cast<int64_t>(hd.targets.size());
    const torch::Tensor hid = leaky(torch::addmm(hd.b1, src, hd.w1)).view({n, ks, sizes_.head_hidden});
    outs.push_back((hid * hd.w2).sum(2) + hd.b2);  // [N,K_s]
  }
  return torch::cat(outs, 1).index_select(1, unsort_);
}

void LandmarkNetImpl::initialise(uint64_t seed) {
  torch::NoGradGuard no_grad;
  Rng rng(seed, 0x1417);
  for (auto& p : parameters()) p.zero_();  // biases (set_output_bias may follow)
  // Draws one Xavier block into rows [row0, row0+rows) of the flat view.
  auto fill = [&](torch::Tensor& t, int64_t offset, int64_t count, double fan_in, double fan_out) {
    torch::Tensor block = torch::empty({count});
    xavier(block, rng, fan_in, fan_out);
    t.view({-1}).narrow(0, offset, count).copy_(block);
  };
  auto fill_all = [&](torch::Tensor& t, double fan_in, double fan_out) { fill(t, 0, t.numel(), fan_in, fan_out); };
  for (auto& w : mlp_w_) fill_all(w, static_cast<double>(w.size(1)), static_cast<double>(w.size(0)));
  if (variant_ == Variant::None) return;
  const int64_t c1 = sizes_.conv1, c2 = sizes_.conv2, kw = sizes_.kernel, h = sizes_.hidden;
  if (sizes_.context > 0) {
    fill_all(ctx_w0_, static_cast<double>(kLandmarkFloats), static_cast<double>(sizes_.context));
    fill_all(ctx_w1_, static_cast<double>(sizes_.context), static_cast<double>(sizes_.context));
  }
  fill_all(conv1_w_, 2.0 * kw, static_cast<double>(c1 * kw));  // the conv's fans
  fill_all(conv2_w_, static_cast<double>(c1 * kw), static_cast<double>(c2 * kw));
  for (int64_t r = 0; r < r_; ++r) {
    const auto len = static_cast<int64_t>(regions_.regions[static_cast<size_t>(r)].points.size());
    // region_w[r] is [C2*L, H] with row c*L + l; only l < len are real inputs.
    for (int64_t c = 0; c < c2; ++c) {
      fill(region_w_, (r * c2 * l_ + c * l_) * h, len * h, static_cast<double>(c2 * len), static_cast<double>(h));
    }
  }
  if (variant_ == Variant::Conv) return;
  for (int64_t g = 0; g < g_; ++g) {
    const auto members = static_cast<int64_t>(regions_.groups[static_cast<size_t>(g)].regions.size());
    fill(group_w_, g * gr_ * h * h, members * h * h, static_cast<double>(members * h), static_cast<double>(h));
  }
  for (Heads& hd : heads_) {
    fill_all(hd.w1, static_cast<double>(h + sizes_.context), static_cast<double>(sizes_.head_hidden));
    fill_all(hd.w2, static_cast<double>(sizes_.head_hidden), 1.0);
  }
}

FusedAdam::FusedAdam(std::vector<torch::Tensor> params, const Options& o) : params_(std::move(params)), o_(o) {
  for (const auto& p : params_) {
    if (!p.is_contiguous() || p.scalar_type() != torch::kFloat) throw Error("FusedAdam: parameters must be contiguous float");
    m_.push_back(torch::zeros_like(p));
    v_.push_back(torch::zeros_like(p));
  }
}

void FusedAdam::step() {
  ++step_;
  const double bc1 = 1 - std::pow(o_.beta1, static_cast<double>(step_));
  const double bc2 = 1 - std::pow(o_.beta2, static_cast<double>(step_));
  const auto b1 = static_cast<float>(o_.beta1), b2 = static_cast<float>(o_.beta2);
  const auto a1 = static_cast<float>(1 - o_.beta1), a2 = static_cast<float>(1 - o_.beta2);
  const auto wd = static_cast<float>(o_.weight_decay), eps = static_cast<float>(o_.eps);
  const auto sqrt_bc2 = static_cast<float>(std::sqrt(bc2)), step_size = static_cast<float>(-o_.lr / bc1);
  const auto keep = static_cast<float>(1.0 - o_.lr * o_.decoupled);
  torch::NoGradGuard no_grad;
  for (size_t i = 0; i < params_.size(); ++i) {
    torch::Tensor& g = params_[i].mutable_grad();
    if (!g.defined()) throw Error("FusedAdam: a parameter has no gradient (step before backward?)");
    float* p = params_[i].data_ptr<float>();
    float* gr = g.data_ptr<float>();
    float* m = m_[i].data_ptr<float>();
    float* v = v_[i].data_ptr<float>();
    const int64_t n = params_[i].numel();
    for (int64_t j = 0; j < n; ++j) {
      if (o_.decoupled > 0) p[j] *= keep;
      const float grad = gr[j] + wd * p[j];
      m[j] = m[j] * b1 + a1 * grad;
      v[j] = v[j] * b2 + a2 * grad * grad;
      const float denom = std::sqrt(v[j]) / sqrt_bc2 + eps;
      p[j] = p[j] + step_size * (m[j] / denom);
      gr[j] = 0.f;
    }
  }
}

void FusedAdam::save(torch::serialize::OutputArchive& a) const {
  a.write("step", torch::tensor(step_));
  for (size_t i = 0; i < params_.size(); ++i) {
    a.write(joined("m", std::to_string(i)), m_[i]);
    a.write(joined("v", std::to_string(i)), v_[i]);
  }
}

void FusedAdam::load(torch::serialize::InputArchive& a) {
  torch::Tensor step;
  a.read("step", step);
  step_ = step.item<int64_t>();
  for (size_t i = 0; i < params_.size(); ++i) {
    torch::Tensor m, v;
    a.read(joined("m", std::to_string(i)), m);
    a.read(joined("v", std::to_string(i)), v);
    if (!m.sizes().equals(m_[i].sizes()) || !v.sizes().equals(v_[i].sizes())) {
      throw Error("FusedAdam: optimizer state does not fit the parameters");
    }
    m_[i].copy_(m);
    v_[i].copy_(v);
  }
}

std::array<torch::Tensor, 3> loss_terms(const torch::Tensor& pred, const torch::Tensor& truth, double w_all,
                                        double w_active) {
  const torch::Tensor sq = (pred - truth).square();
  const torch::Tensor mask = (truth > 0).to(torch::kFloat);
  const torch::Tensor all = sq.mean();
  const torch::Tensor active = (sq * mask).sum() / mask.sum().clamp_min(1.0);
  return {w_all * all + w_active * active, all, active};
}

std::array<torch::Tensor, 3> loss_terms_part(const torch::Tensor& pred, const torch::Tensor& truth, double w_all,
                                             double w_active, double entries, double active) {
  const torch::Tensor sq = (pred - truth).square();
  const torch::Tensor mask = (truth > 0).to(torch::kFloat);
  const torch::Tensor all = sq.sum() / entries;
  const torch::Tensor act = (sq * mask).sum() / std::max(1.0, active);
  return {w_all * all + w_active * act, all, act};
}

int64_t LandmarkNetImpl::parameter_count() const {
  int64_t total = 0;
  for (const auto& p : parameters()) total += p.numel();
  if (variant_ == Variant::None) return total;
  // Subtract the padded (always zero) rows.
  const int64_t c2 = sizes_.conv2, h = sizes_.hidden;
  for (const auto& reg : regions_.regions) total -= c2 * (l_ - static_cast<int64_t>(reg.points.size())) * h;
  if (variant_ != Variant::Full) return total;
  for (const auto& grp : regions_.groups) total -= (gr_ - static_cast<int64_t>(grp.regions.size())) * h * h;
  return total;
}

std::vector<float> run_net(LandmarkNet& net, const float* landmarks, size_t n, size_t k) {
  torch::NoGradGuard no_grad;
  net->eval();
  std::vector<float> out(n * k);
  constexpr size_t kBatch = 1024;
  for (size_t b = 0; b < n; b += kBatch) {
    const auto m = static_cast<int64_t>(std::min(kBatch, n - b));
    const torch::Tensor x = torch::from_blob(const_cast<float*>(landmarks + b * kLandmarkFloats), {m, 68, 2}, torch::kFloat);
    const torch::Tensor p = net->forward(x).contiguous();
    std::copy_n(p.data_ptr<float>(), static_cast<size_t>(m) * k, &out[b * k]);
  }
  return out;
}

}  // namespace fxr::train
