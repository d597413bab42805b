#!/usr/bin/env python3
"""Python references for fxr's trainer, on Debian's python3-torch.

  speed: fxr's `full` network (paper layout) and the paper's training loop,
         for the speed comparison only (scripts/bench.sh train). It reads the
         dataset and the run's model.json (regions, sizes, alignment
         template) that `fxr train` wrote, and does the same work per epoch:
         shuffle, Gaussian landmark noise, re-alignment (vectorised Umeyama),
         batches of 16, Adam, the paper's loss. Prints samples/s.
  mlp:   the plain-MLP accuracy reference every fxr variant must beat
         (fxr ablate puts it in its table): 136-512-512-K, inputs standardised
         per coordinate on the training split, linear output clipped to
         [0,1] when predicting, MSE, Adam 1e-3, batch 128, 25 epochs, on the
         run's own split.json and landmark source (dataset, projected, or
         mapped through the run's conventions.json, reimplemented here from
         the file). Writes test-split metrics as JSON (per-target R2 too)."""
import argparse
import json
import sys
import time

import h5py
import numpy as np
import torch
import yaml


def regions_from(meta):
    doc = yaml.safe_load(meta["regions_yaml"])
    regions = list(doc["regions"].items())
    groups = list((doc.get("groups") or {}).items())
    index = {name: i for i, (name, _) in enumerate(regions)}
    for j, (name, _) in enumerate(groups):
        index[name] = len(regions) + j
    group_members = [[index[r] for r in members] for _, members in groups]
    target_source = [index[doc["targets"][t]] for t in meta["blendshape_names"]]
    return [pts for _, pts in regions], group_members, target_source


class Full(torch.nn.Module):
    """The batched `full` network: grouped conv over padded regions, group
    MLPs and per-target heads as einsums (the same layout as train/network.cpp)."""

    def __init__(self, regions, groups, target_source, sizes, align_size):
        super().__init__()
        c1, c2, kw, h, hh = sizes["conv1"], sizes["conv2"], sizes["kernel"], sizes["hidden"], sizes["head_hidden"]
        self.r, self.l, self.c1, self.c2, self.h, self.pad = len(regions), max(map(len, regions)), c1, c2, h, kw // 2
        self.g, self.gr = len(groups), max(map(len, groups))
        self.half = align_size / 2.0
        idx, mask = [], []
        for pts in regions:
            idx += pts + [0] * (self.l - len(pts))
            mask += [1.0] * len(pts) + [0.0] * (self.l - len(pts))
        self.register_buffer("point_index", torch.tensor(idx))
        self.register_buffer("mask", torch.tensor(mask).view(1, self.r, 1, self.l))
        gidx, gmask = [], []
        for m in groups:
            gidx += m + [0] * (self.gr - len(m))
            gmask += [1.0] * len(m) + [0.0] * (self.gr - len(m))
        self.register_buffer("group_index", torch.tensor(gidx))
        self.register_buffer("group_mask", torch.tensor(gmask).view(1, self.g, self.gr, 1))
        self.register_buffer("target_index", torch.tensor(target_source))
        k = len(target_source)
        p = torch.nn.Parameter
        self.conv1_w, self.conv1_b = p(torch.empty(self.r * c1, 2, kw)), p(torch.zeros(self.r * c1))
        self.conv2_w, self.conv2_b = p(torch.empty(self.r * c2, c1, kw)), p(torch.zeros(self.r * c2))
        self.region_w, self.region_b = p(torch.zeros(self.r, c2 * self.l, h)), p(torch.zeros(self.r, h))
        self.group_w, self.group_b = p(torch.zeros(self.g, self.gr * h, h)), p(torch.zeros(self.g, h))
        self.head1_w, self.head1_b = p(torch.empty(k, h, hh)), p(torch.zeros(k, hh))
        self.head2_w, self.head2_b = p(torch.empty(k, hh)), p(torch.zeros(k))
        with torch.no_grad():
            for w in (self.conv1_w, self.conv2_w, self.head1_w, self.head2_w):
                torch.nn.init.xavier_uniform_(w)
            for r, pts in enumerate(regions):
                block = self.region_w[r].view(c2, self.l, h)[:, : len(pts)]
                a = (6.0 / (c2 * len(pts) + h)) ** 0.5
                block.uniform_(-a, a)
            for g, m in enumerate(groups):
                a = (6.0 / (len(m) * h + h)) ** 0.5
                self.group_w[g, : len(m) * h].uniform_(-a, a)

    def forward(self, x):
        n = x.shape[0]
        lr = lambda t: torch.nn.functional.leaky_relu(t, 0.01)
        x = (x - self.half) / self.half
        t = x.index_select(1, self.point_index).view(n, self.r, self.l, 2).permute(0, 1, 3, 2) * self.mask
        t = t.reshape(n, self.r * 2, self.l)
        t = lr(torch.nn.functional.conv1d(t, self.conv1_w, self.conv1_b, padding=self.pad, groups=self.r))
        t = (t.view(n, self.r, self.c1, self.l) * self.mask).view(n, self.r * self.c1, self.l)
        t = lr(torch.nn.functional.conv1d(t, self.conv2_w, self.conv2_b, padding=self.pad, groups=self.r))
        t = (t.view(n, self.r, self.c2, self.l) * self.mask).reshape(n, self.r, self.c2 * self.l)
        rv = lr(torch.einsum("nrf,rfh->nrh", t, self.region_w) + self.region_b)
        gv = rv.index_select(1, self.group_index).view(n, self.g, self.gr, self.h) * self.group_mask
        gv = lr(torch.einsum("ngf,gfh->ngh", gv.reshape(n, self.g, self.gr * self.h), self.group_w) + self.group_b)
        src = torch.cat([rv, gv], 1).index_select(1, self.target_index)
        hid = lr(torch.einsum("nkh,khj->nkj", src, self.head1_w) + self.head1_b)
        return torch.sigmoid((hid * self.head2_w).sum(2) + self.head2_b)


def align_batch(points, template, fit):
    """Umeyama similarity of each [68,2] set onto the template (fit points), applied to all points."""
    src, dst = points[:, fit], template[fit][None]
    ms, md = src.mean(1, keepdims=True), dst.mean(1, keepdims=True)
    a, b = src - ms, dst - md
    cov = np.einsum("npi,npj->nij", b, a) / len(fit)
    u, s, vt = np.linalg.svd(cov)
    d = np.ones((len(points), 2))
    d[np.linalg.det(u) * np.linalg.det(vt) < 0, 1] = -1
    rot = np.einsum("nij,nj,njk->nik", u, d, vt)
    var = (a ** 2).sum((1, 2)) / len(fit)
    scale = (s * d).sum(1) / var
    out = scale[:, None, None] * np.einsum("nij,npj->npi", rot, points - ms) + md
    return out.astype(np.float32)


def umeyama_own(points, template, fit):
    """align_batch in float64 (the conventions fit aligns projected points on themselves)."""
    return align_batch(points.astype(np.float64), template, fit).astype(np.float64)


def conventions_map(conv, projected, pose):
    """fxr's Conventions::map: projected [N,68,2] aligned on themselves, pose [N,3] degrees."""
    unit = conv["pose_unit_deg"]
    y, p, r = (pose[:, i].astype(np.float64) / unit for i in range(3))
    feats = [np.ones_like(y)]
    for d in range(1, conv["pose_degree"] + 1):
        for a in range(d, -1, -1):
            for b in range(d - a, -1, -1):
                feats.append(y ** a * p ** b * r ** (d - a - b))
    if conv["pose_degree"] >= 2:
        feats += [np.abs(y), np.abs(y) * p]
    flat = projected.reshape(len(projected), 136)
    m = conv["shape_modes"]
    if m:
        basis = np.array(conv["shape_basis"], dtype=np.float64).reshape(m, 136)
        feats += list(((flat - np.array(conv["shape_mean"])) @ basis.T).T)
    x = np.stack(feats, 1)
    coef = np.array(conv["coefficients"], dtype=np.float64).reshape(x.shape[1], 136)
    return flat + x @ coef


def mlp_reference(args):
    torch.set_num_threads(args.threads)
    torch.manual_seed(1)
    rng = np.random.default_rng(1)
    split = json.load(open(args.split))
    with h5py.File(args.data, "r") as f:
        weights = f["weights"][()].astype(np.float32)
        template = f["template"][()].astype(np.float64)
        fit = [0, 16, 27, 28, 29, 30, 31, 33, 35, 36, 39, 42, 45]  # face::rigid_landmarks()
        if args.landmarks == "dataset":
            x = f["landmarks"][()].reshape(-1, 136).astype(np.float64)
        else:
            x = umeyama_own(f["landmarks_projected"][()], template, fit).reshape(-1, 136)
            if args.landmarks == "mapped":
                conv = json.load(open(args.conventions))
                base = conventions_map(conv, x.reshape(-1, 68, 2), f["pose"][()])
                factor = np.array(conv["noise_factor"], dtype=np.float64).reshape(136, 136)
    train, test = np.array(split["train"]), np.array(split["test"])

    def inputs():  # mapped: a fresh draw of the detector noise, aligned on itself
        if args.landmarks != "mapped":
            return x.astype(np.float32)
        noisy = base + args.conventions_noise * rng.normal(size=base.shape) @ factor.T
        return align_batch(noisy.reshape(-1, 68, 2), template, fit).reshape(-1, 136)

    x0 = inputs()
    mean, std = x0[train].mean(0), x0[train].std(0).clip(1e-3)
    xs = torch.from_numpy((x0 - mean) / std)
    y = torch.from_numpy(weights)
    k = weights.shape[1]
    net = torch.nn.Sequential(torch.nn.Linear(136, 512), torch.nn.ReLU(), torch.nn.Linear(512, 512), torch.nn.ReLU(),
                              torch.nn.Linear(512, k))
    adam = torch.optim.Adam(net.parameters(), lr=1e-3)
    t0 = time.perf_counter()
    for epoch in range(args.epochs):
        if epoch > 0 and args.landmarks == "mapped":
            xs = torch.from_numpy((inputs() - mean) / std)
        order = torch.from_numpy(train[rng.permutation(len(train))])
        for b in range(0, len(order), 128):
            i = order[b : b + 128]
            loss = ((net(xs[i]) - y[i]) ** 2).mean()
            adam.zero_grad()
            loss.backward()
            adam.step()
        print(f"plain MLP epoch {epoch + 1}/{args.epochs}: loss {loss.item():.5f}", file=sys.stderr)
    seconds = time.perf_counter() - t0
    with torch.no_grad():
        pred = net(xs[test]).clamp(0, 1).numpy()
    truth = weights[test]
    per_mse = ((pred - truth) ** 2).mean(0)
    var = truth.var(0)
    r2 = np.where(var > 0, 1 - per_mse / np.where(var > 0, var, 1), np.nan)
    finite = r2[np.isfinite(r2)]
    active = truth > 0
    names = json.load(open(args.split.replace("split.json", "model.json")))["blendshape_names"]
    out = {"method": "plain MLP (PyTorch)", "samples": int(len(test)), "mse_all": float(per_mse.mean()),
           "mse_active": float(((pred - truth) ** 2)[active].mean()), "median_r2": float(np.median(finite)),
           "learned_targets": int((finite > 0.5).sum()), "train_seconds": seconds, "epochs": args.epochs,
           "parameters": int(sum(p.numel() for p in net.parameters())), "landmarks": args.landmarks,
           "per_target_r2": {n: (None if not np.isfinite(v) else float(v)) for n, v in zip(names, r2)},
           "per_target_mse": {n: float(v) for n, v in zip(names, per_mse)}}
    with open(args.out + ".tmp", "w") as f:
        json.dump(out, f, indent=1)
    import os
    os.replace(args.out + ".tmp", args.out)
    print(f"plain MLP: test MSE {out['mse_all']:.5f}, median R2 {out['median_r2']:.3f}, "
          f"{out['learned_targets']} learned targets (R2 > 0.5), {seconds:.0f} s")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="mode", required=True)
    sp = sub.add_parser("speed", help="samples/s of the paper's full network and loop")
    sp.add_argument("--data", required=True)
    sp.add_argument("--run", required=True, help="run directory of fxr train (model.json, split.json)")
    sp.add_argument("--epochs", type=int, default=1)
    sp.add_argument("--limit", type=int, default=0, help="train on at most this many samples")
    sp.add_argument("--threads", type=int, default=1)
    mp = sub.add_parser("mlp", help="the plain-MLP accuracy reference on a run's split")
    mp.add_argument("--data", required=True)
    mp.add_argument("--split", required=True, help="split.json of an fxr run (model.json beside it)")
    mp.add_argument("--landmarks", choices=["dataset", "projected", "mapped"], default="dataset")
    mp.add_argument("--conventions", help="conventions.json (for --landmarks mapped)")
    mp.add_argument("--conventions-noise", type=float, default=1.0)
    mp.add_argument("--epochs", type=int, default=25)
    mp.add_argument("--threads", type=int, default=1)
    mp.add_argument("--out", required=True, help="metrics .json")
    args = ap.parse_args()
    if args.mode == "mlp":
        if args.landmarks == "mapped" and not args.conventions:
            ap.error("--landmarks mapped needs --conventions")
        return mlp_reference(args)
    torch.set_num_threads(args.threads)
    torch.manual_seed(1)
    meta = json.load(open(f"{args.run}/model.json"))
    split = json.load(open(f"{args.run}/split.json"))
    cfg = yaml.safe_load(meta["config_yaml"]) if meta["config_yaml"] else {}
    with h5py.File(args.data, "r") as f:
        lm = f["landmarks"][()].astype(np.float32)
        w = f["weights"][()].astype(np.float32)
    train = np.array(split["train"])
    if args.limit:
        train = train[: args.limit]
    regions, groups, target_source = regions_from(meta)
    al = meta["alignment"]
    template = np.array(al["points"], dtype=np.float64)
    fit = np.array(al["fit_indices"])
    net = Full(regions, groups, target_source, meta["network"], al["size"])
    adam = torch.optim.Adam(net.parameters(), lr=cfg.get("lr", 5e-5), betas=(0.5, 0.999), eps=1e-10, weight_decay=1e-7)
    noise_iod = cfg.get("noise_iod", 0.03)
    rng = np.random.default_rng(1)
    rates = []
    for epoch in range(args.epochs):
        t0 = time.perf_counter()
        order = rng.permutation(train)
        x = lm[order].astype(np.float64)
        iod = np.linalg.norm(x[:, 45] - x[:, 36], axis=1)
        x = align_batch(x + rng.normal(size=x.shape) * (noise_iod * iod)[:, None, None], template, fit)
        y = w[order]
        xt, yt = torch.from_numpy(x), torch.from_numpy(y)
        for b in range(0, len(order), 16):
            p = net(xt[b : b + 16])
            t = yt[b : b + 16]
            sq = (p - t) ** 2
            mask = (t > 0).float()
            loss = sq.mean() + 0.1 * (sq * mask).sum() / mask.sum().clamp(min=1)
            adam.zero_grad()
            loss.backward()
            adam.step()
        seconds = time.perf_counter() - t0
        rates.append(len(order) / seconds)
        print(f"reference full epoch {epoch + 1}: loss {loss.item():.5f}, {rates[-1]:.0f} samples/s", file=sys.stderr)
    print(f"{rates[-1]:.1f}")  # the last epoch: warmed up, like the C++ figure


if __name__ == "__main__":
    main()
