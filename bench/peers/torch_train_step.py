#!/usr/bin/python3
"""PyTorch peer of bench/train_step_bench.cc: one training step of each policy's default model.

The same models as the shipped default configs (baselines/configs/*.yaml, policy/configs/difftop.yaml) on
lift_cube's observation shapes (proprio 6, privileged state --state-dim, one 84 x 84 camera, 512 points,
action_dim 5): the same layer sizes, activations, losses, batch, optimizer (AdamW with the config's betas and
weight decay, global-norm gradient clipping where the config sets it, Diffusion's EMA of the weights). One
step = draw the step's random numbers (augmentation shifts, counter-examples, noise and timesteps), forward,
loss, backward, clip, AdamW step (and EMA), timed with a warm-up and repetitions on --threads threads
(torch.set_num_threads and set_num_interop_threads).

Architectures (read from our code):
  encoders (perception/encoders/): state: MLP [n_obs (P + S)] -> 256 -> 256 -> 64, ReLU; rgb: the uint8
    frames stacked on channels (3 n_obs) scaled to [-0.5, 0.5], random shift (pad 4, replicate), 4 conv 3x3
    (32 channels, strides 2 1 1 1, no padding) with ReLU, Linear -> 64, LayerNorm, tanh; pointcloud: per
    point Linear -> LayerNorm -> ReLU for 64, 128, 256, max over the 512 points of each frame, the n_obs
    frames' features concatenated, Linear -> 64. Every encoder appends the window's proprio (n_obs P).
  bc: MLP 256-256 ReLU -> 16 x 5 actions, MSE. residual: MLP on [latent; base chunk] 256-256 ReLU, tanh
    output, loss MSE of base + 0.5 delta (the base chunk is data: cached before training in ours).
  bc_rnn: one-frame encoder on B x 10 frames, GRU 2 x 400, Linear 400 -> 5, MSE, batch 32 windows.
  ibc: energy MLP [latent; action] 256-256 ReLU -> 1 on the positive and 256 uniform counter-examples per
    sample, InfoNCE (cross-entropy over -E), batch 32.
  diffusion: FiLM MLP denoiser: sinusoidal timestep embedding 128 -> Linear 512 -> Mish -> Linear 128;
    c = [time; latent]; 3 layers of 256: Linear, FiLM (scale, bias) from Mish -> Linear(c -> 512), Mish;
    Linear -> 80; DDPM squaredcos_cap_v2 with 100 steps, epsilon MSE, AdamW betas (0.95, 0.999), no
    clipping, EMA of the weights after every step.
  difftop: Theseus is not in Debian, so the peer is the nearest thing in plain torch: the same encoder, latent
    dynamics (MLP 256-256 ELU, residual) and cost (MLP 128 ELU -> 16 residuals per step, terminal cost,
    magnitude residuals against the initial chunk) and the trajectory solve as 10 unrolled Levenberg-Marquardt
    iterations with a fixed damping 0.01 (our max_iterations and initial damping), batched over the 64
    problems, the Jacobian by forward mode written out (tangents through the MLPs, causal as ours: step k
    carries the tangents of a_0 .. a_k; functorch.jacfwd under vmap took 34 s per step), the normal
    equations by Cholesky,
    the box by clamping, and the gradient by backpropagation through the unrolled iterations (our default is
    the implicit Gauss-Newton backward); plus the latent-consistency loss over 3 steps against the encoded
    next observations. The initial chunk is data (a base policy's cached chunks in ours).

Prints the BLAS torch loaded (torch.__config__.show() and the BLAS libraries in /proc/self/maps) and one
JSON line per row: {"name": "train_step/<policy>_<obs>/threads:<n>", "ms_min", "ms_median", "steps", ...}.
  LD_LIBRARY_PATH=/usr/lib/x86_64-linux-gnu/openblas-openmp /usr/bin/python3 bench/peers/torch_train_step.py \
      --threads 1 [--policy bc --obs state] [--min-time 2 --reps 10]
"""

import argparse
import json
import math
import os
import statistics
import time

import torch
import torch.nn as nn
import torch.nn.functional as F

P, NA, IMG, NPTS = 6, 5, 84, 512


def mlp(dims, act, out_act=None):
    layers = []
    for i in range(len(dims) - 1):
        layers.append(nn.Linear(dims[i], dims[i + 1]))
        if i + 2 < len(dims):
            layers.append(act())
    if out_act is not None:
        layers.append(out_act())
    return nn.Sequential(*layers)


class Encoder(nn.Module):
    """[features; proprio] of a window of n_obs frames (see the module docstring)."""

    def __init__(self, obs, n_obs, state_dim):
        super().__init__()
        self.obs, self.n_obs = obs, n_obs
        if obs == "state":
            self.net = mlp([n_obs * (P + state_dim), 256, 256, 64], nn.ReLU)
        elif obs == "rgb":
            c, size, convs = 3 * n_obs, IMG, []
            for i, stride in enumerate([2, 1, 1, 1]):
                convs += [nn.Conv2d(c if i == 0 else 32, 32, 3, stride=stride), nn.ReLU()]
                size = (size - 3) // stride + 1
            self.net = nn.Sequential(*convs, nn.Flatten(), nn.Linear(32 * size * size, 64), nn.LayerNorm(64),
                                     nn.Tanh())
        else:
            point_layers, prev = [], 3
            for w in [64, 128, 256]:
                point_layers += [nn.Linear(prev, w), nn.LayerNorm(w), nn.ReLU()]
                prev = w
            self.point_net = nn.Sequential(*point_layers)
            self.out = nn.Linear(256 * n_obs, 64)
        self.latent_dim = 64 + n_obs * P

    def forward(self, batch, train=True):
        proprio = batch["proprio"]  # (B, n_obs P)
        if self.obs == "state":
            f = self.net(torch.cat([proprio, batch["state"]], 1))
        elif self.obs == "rgb":
            x = batch["rgb"].float() * (1.0 / 255.0) - 0.5  # (B, 3 n_obs, 84, 84)
            if train:
                x = random_shift(x, 4)
            f = self.net(x)
        else:
            pts = batch["points"]  # (B, n_obs, N, 3)
            h = self.point_net(pts).amax(dim=2)  # (B, n_obs, 256)
            f = self.out(h.flatten(1))
        return torch.cat([f, proprio], 1)


def random_shift(x, pad):
    """DrQ's random shift: replicate-pad by `pad` and crop back at a random offset per sample."""
    n, _, h, w = x.shape
    padded = F.pad(x, (pad, pad, pad, pad), mode="replicate")
    offsets = torch.randint(0, 2 * pad + 1, (n, 2))
    return torch.stack([padded[i, :, dy:dy + h, dx:dx + w] for i, (dy, dx) in enumerate(offsets.tolist())])


def make_obs(obs, batch, n_obs, state_dim):
    b = {"proprio": torch.randn(batch, n_obs * P)}
    if obs == "state":
        b["state"] = torch.randn(batch, n_obs * state_dim)
    elif obs == "rgb":
        b["rgb"] = torch.randint(0, 256, (batch, 3 * n_obs, IMG, IMG), dtype=torch.uint8)
    else:
        b["points"] = torch.randn(batch, n_obs, NPTS, 3) * 0.1
    return b


# ---- policies: each returns (modules, optimizer config, step function computing the loss) ----


def build_bc(obs, sd):
    enc = Encoder(obs, 2, sd)
    head = mlp([enc.latent_dim, 256, 256, 16 * NA], nn.ReLU)
    data = make_obs(obs, 64, 2, sd)
    target = torch.rand(64, 16 * NA) * 2 - 1
    return [enc, head], dict(lr=1e-3, betas=(0.9, 0.999), wd=1e-6, clip=10.0, batch=64), \
        lambda: F.mse_loss(head(enc(data)), target)


def build_residual(obs, sd):
    enc = Encoder(obs, 2, sd)
    head = mlp([enc.latent_dim + 16 * NA, 256, 256, 16 * NA], nn.ReLU, nn.Tanh)
    data = make_obs(obs, 64, 2, sd)
    base = torch.rand(64, 16 * NA) * 2 - 1
    target = torch.rand(64, 16 * NA) * 2 - 1

    def loss():
        delta = head(torch.cat([enc(data), base], 1))
        return F.mse_loss(base + 0.5 * delta, target)

    return [enc, head], dict(lr=1e-3, betas=(0.9, 0.999), wd=1e-6, clip=10.0, batch=64), loss


def build_bc_rnn(obs, sd):
    batch, seq = 32, 10
    enc = Encoder(obs, 1, sd)
    gru = nn.GRU(enc.latent_dim, 400, num_layers=2, batch_first=True)
    head = nn.Linear(400, NA)
    data = make_obs(obs, batch * seq, 1, sd)
    target = torch.rand(batch, seq, NA) * 2 - 1

    def loss():
        z = enc(data).view(batch, seq, -1)
        h, _ = gru(z)
        return F.mse_loss(head(h), target)

    return [enc, gru, head], dict(lr=1e-3, betas=(0.9, 0.999), wd=1e-6, clip=10.0, batch=batch), loss


def build_ibc(obs, sd):
    batch, k = 32, 256
    enc = Encoder(obs, 2, sd)
    energy = mlp([enc.latent_dim + NA, 256, 256, 1], nn.ReLU)
    data = make_obs(obs, batch, 2, sd)
    positive = torch.rand(batch, 1, NA) * 2 - 1
    labels = torch.zeros(batch, dtype=torch.long)

    def loss():
        z = enc(data)
        counter = torch.rand(batch, k, NA) * 2 - 1
        actions = torch.cat([positive, counter], 1)  # (B, k + 1, na)
        x = torch.cat([z.unsqueeze(1).expand(-1, k + 1, -1), actions], 2)
        e = energy(x).squeeze(2)
        return F.cross_entropy(-e, labels)

    return [enc, energy], dict(lr=1e-3, betas=(0.9, 0.999), wd=1e-6, clip=0.0, batch=batch), loss


class FilmMlpDenoiser(nn.Module):
    def __init__(self, cond_dim, sample_dim, embed=128, widths=(256, 256, 256)):
        super().__init__()
        self.embed = embed
        self.time = nn.Sequential(nn.Linear(embed, 4 * embed), nn.Mish(), nn.Linear(4 * embed, embed))
        film_dim = embed + cond_dim
        self.linears, self.films = nn.ModuleList(), nn.ModuleList()
        prev = sample_dim
        for w in widths:
            self.linears.append(nn.Linear(prev, w))
            self.films.append(nn.Sequential(nn.Mish(), nn.Linear(film_dim, 2 * w)))
            prev = w
        self.out = nn.Linear(prev, sample_dim)

    def forward(self, x, t, cond):
        half = self.embed // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32) / (half - 1))
        args = t.float().unsqueeze(1) * freqs.unsqueeze(0)
        c = torch.cat([self.time(torch.cat([args.sin(), args.cos()], 1)), cond], 1)
        h = x
        for lin, film in zip(self.linears, self.films):
            u = lin(h)
            scale, bias = film(c).chunk(2, dim=1)
            h = F.mish(scale * u + bias)
        return self.out(h)


def squaredcos_alphas_cumprod(steps):
    f = [math.cos((i / steps + 0.008) / 1.008 * math.pi / 2) ** 2 for i in range(steps + 1)]
    betas = [min(1 - f[i + 1] / f[i], 0.999) for i in range(steps)]
    return torch.cumprod(1 - torch.tensor(betas, dtype=torch.float32), 0)


def build_diffusion(obs, sd):
    batch, rows = 64, 16 * NA
    enc = Encoder(obs, 2, sd)
    den = FilmMlpDenoiser(enc.latent_dim, rows)
    data = make_obs(obs, batch, 2, sd)
    actions = torch.rand(batch, rows) * 2 - 1
    acp = squaredcos_alphas_cumprod(100)

    def loss():
        z = enc(data)
        t = torch.randint(0, 100, (batch,))
        eps = torch.randn(batch, rows)
        a = acp[t].unsqueeze(1)
        xt = a.sqrt() * actions + (1 - a).sqrt() * eps
        return F.mse_loss(den(xt, t, z), eps)

    return [enc, den], dict(lr=1e-3, betas=(0.95, 0.999), wd=1e-6, clip=0.0, batch=batch, ema=True), loss


def mlp_tangent(seq, x, dx):
    """The MLP's output and its Jacobian-vector products: x (B, n), dx (B, D, n) -> y (B, m), dy (B, D, m).
    Forward mode by hand, as our solver's Tangent passes (Linear and ELU layers only)."""
    for layer in seq:
        if isinstance(layer, nn.Linear):
            x, dx = layer(x), dx @ layer.weight.t()
        else:  # ELU (alpha 1): y' = 1 for x > 0, exp(x) otherwise
            dx = dx * torch.where(x > 0, torch.ones_like(x), torch.exp(x)).unsqueeze(1)
            x = F.elu(x)
    return x, dx


def build_difftop(obs, sd):
    batch, H, K, iters, damping = 64, 8, 3, 10, 0.01
    n = H * NA
    enc = Encoder(obs, 2, sd)
    nz = enc.latent_dim
    dyn = mlp([nz + NA, 256, 256, nz], nn.ELU)
    cost = mlp([nz + NA, 128, 16], nn.ELU)
    data = make_obs(obs, batch, 2, sd)
    next_data = make_obs(obs, batch * K, 2, sd)
    expert = torch.rand(batch, H, NA) * 2 - 1
    a_init = (torch.rand(batch, n) * 2 - 1) * 0.9
    eye_na = torch.eye(NA).expand(batch, NA, NA)

    def residual_and_jacobian(a, z0):
        """R (B, nr) and J^T (B, n, nr) of the vector-form residual, exploiting causality as ours does:
        the dynamics at step k carry only the tangents of a_0 .. a_k."""
        z, dz = z0, torch.zeros(batch, 0, nz)
        rs, jts = [], []
        for k in range(H + 1):
            a_k = a[:, k * NA:(k + 1) * NA] if k < H else torch.zeros(batch, NA)
            x = torch.cat([z, a_k], 1)
            dx = torch.cat([dz, torch.zeros(batch, dz.shape[1], NA)], 2)
            if k < H:
                dx = torch.cat([dx, torch.cat([torch.zeros(batch, NA, nz), eye_na], 2)], 1)
            r, dr = mlp_tangent(cost, x, dx)
            rs.append(r)
            jts.append(F.pad(dr, (0, 0, 0, n - dr.shape[1])))
            if k < H:
                d, dd = mlp_tangent(dyn, x, dx)
                z, dz = z + d, F.pad(dz, (0, 0, 0, NA)) + dd
        rs.append(a - a_init)  # magnitude residuals against the initial chunk (weight 1)
        jts.append(torch.eye(n).expand(batch, n, n))
        return torch.cat(rs, 1), torch.cat(jts, 2)

    eye = torch.eye(n)

    def solve(z0):
        a = a_init.clone()
        for _ in range(iters):
            r, jt = residual_and_jacobian(a, z0)
            lhs = jt @ jt.transpose(1, 2) + damping * eye
            step = torch.cholesky_solve(-(jt @ r.unsqueeze(2)), torch.linalg.cholesky(lhs)).squeeze(2)
            a = (a + step).clamp(-1.0, 1.0)
        return a

    def loss():
        z0 = enc(data)
        bc = F.mse_loss(solve(z0), expert.flatten(1))
        with torch.no_grad():
            targets = enc(next_data, train=False).view(batch, K, nz)
        z, dyn_loss = z0, 0.0
        for k in range(K):
            z = z + dyn(torch.cat([z, expert[:, k]], 1))
            dyn_loss = dyn_loss + 0.9 ** k * ((z - targets[:, k]) ** 2).sum(1).mean() / nz
        return bc + dyn_loss

    return [enc, dyn, cost], dict(lr=1e-3, betas=(0.9, 0.999), wd=1e-6, clip=10.0, batch=batch), loss


BUILDERS = {"bc": build_bc, "bc_rnn": build_bc_rnn, "residual": build_residual, "ibc": build_ibc,
            "diffusion": build_diffusion, "difftop": build_difftop}


def make_step(modules, cfg, loss_fn):
    params = [p for m in modules for p in m.parameters()]
    opt = torch.optim.AdamW(params, lr=cfg["lr"], betas=cfg["betas"], weight_decay=cfg["wd"])
    ema = [p.detach().clone() for p in params] if cfg.get("ema") else None

    def step():
        opt.zero_grad(set_to_none=True)
        loss = loss_fn()
        loss.backward()
        if cfg["clip"] > 0:
            torch.nn.utils.clip_grad_norm_(params, cfg["clip"])
        opt.step()
        if ema is not None:
            with torch.no_grad():
                torch._foreach_mul_(ema, 0.999)
                torch._foreach_add_(ema, [p.detach() for p in params], alpha=0.001)
        return float(loss)

    return step


def time_step(step, warmup, reps, min_time):
    for _ in range(warmup):
        step()
    times = []
    start = time.perf_counter()
    while len(times) < reps or time.perf_counter() - start < min_time:
        t0 = time.perf_counter()
        step()
        times.append(time.perf_counter() - t0)
    return times


def blas_report():
    maps = set()
    with open("/proc/self/maps") as f:
        for line in f:
            path = line.split()[-1] if len(line.split()) >= 6 else ""
            if any(k in path for k in ("blas", "lapack", "mkl", "gomp", "omp")):
                maps.add(path)
    config = torch.__config__.show()
    blas_lines = [l.strip() for l in config.splitlines() if "BLAS" in l or "LAPACK" in l]
    return {"torch": torch.__version__, "config_blas": blas_lines, "loaded": sorted(maps),
            "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE"),
            "OPENBLAS_L2_SIZE": os.environ.get("OPENBLAS_L2_SIZE"),
            "LD_LIBRARY_PATH": os.environ.get("LD_LIBRARY_PATH")}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", action="append", choices=sorted(BUILDERS), help="default: all")
    ap.add_argument("--obs", action="append", choices=["state", "rgb", "pointcloud"], help="default: all")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--state-dim", type=int, default=10, help="lift_cube's privileged state rows")
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--reps", type=int, default=5, help="at least this many timed steps")
    ap.add_argument("--min-time", type=float, default=1.0, help="and at least this many seconds")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.set_num_interop_threads(args.threads)
    torch.manual_seed(0)
    policies = args.policy or ["bc", "bc_rnn", "residual", "ibc", "diffusion", "difftop"]
    modes = args.obs or ["state", "rgb", "pointcloud"]
    print(json.dumps({"blas": blas_report(), "threads": torch.get_num_threads()}), flush=True)
    for policy in policies:
        for obs in modes:
            modules, cfg, loss_fn = BUILDERS[policy](obs, args.state_dim)
            step = make_step(modules, cfg, loss_fn)
            times = time_step(step, args.warmup, args.reps, args.min_time)
            print(json.dumps({"name": f"train_step/{policy}_{obs}/threads:{args.threads}",
                              "ms_min": 1e3 * min(times), "ms_median": 1e3 * statistics.median(times),
                              "steps": len(times), "batch": cfg["batch"],
                              "parameters": sum(p.numel() for m in modules for p in m.parameters())}),
                  flush=True)
    # The libraries loaded by now (the first steps load the BLAS lazily).
    print(json.dumps({"blas_after": blas_report()["loaded"]}), flush=True)


if __name__ == "__main__":
    main()
