#!/usr/bin/env python3
"""A PyTorch behaviour-cloning policy trained on difftop's HDF5 demonstrations (read with h5py) and
evaluated through difftop's own evaluation code on the task's test seeds, so that it gets a row in the
benchmark tables beside the C++ policies.

    PYTHONPATH=build/python /usr/bin/python3 examples/torch_bc.py --out /tmp/torch_bc
    PYTHONPATH=build/python /usr/bin/python3 examples/torch_bc.py --demos out/quick/demos/<file>.h5 \\
        --results out/quick --out /tmp/torch_bc         # adds the column "torch_bc (state)" to its table

Writes <out>/episodes.jsonl (the records of `difftop eval`) and, with --results, adds them to that
results directory (difftop.add_to_results) and rebuilds its table.md. --tiny: a few demonstrations,
steps and episodes (the test suite runs it so).
"""

import argparse
import os
import sys

import h5py
import numpy as np
import torch

import difftop

KEYS = ("agent_pos", "object")  # the state-mode observation (docs/python.md)


def load_demos(path):
    """(observations, actions) of every demonstration: obs[t] is the observation before actions[t]."""
    xs, ys = [], []
    with h5py.File(path, "r") as f:
        for name in f["data"]:
            demo = f["data"][name]
            xs.append(np.concatenate([demo["obs"][k][()] for k in KEYS], axis=1))
            ys.append(demo["actions"][()])
        task = f["data"].attrs["task"].decode()  # string attributes are bytes in h5py
    return task, np.concatenate(xs).astype(np.float32), np.concatenate(ys).astype(np.float32)


class TorchBC:
    """obs dict -> action: an MLP on the standardized state, tanh to [-1, 1]."""

    def __init__(self, x, action_dim, hidden=256):
        self.mean = torch.from_numpy(x.mean(0))
        self.std = torch.from_numpy(x.std(0) + 1e-6)
        self.net = torch.nn.Sequential(
            torch.nn.Linear(x.shape[1], hidden), torch.nn.ReLU(),
            torch.nn.Linear(hidden, hidden), torch.nn.ReLU(),
            torch.nn.Linear(hidden, action_dim), torch.nn.Tanh())

    def forward(self, x):
        return self.net((x - self.mean) / self.std)

    def fit(self, x, y, steps, batch_size=256, lr=1e-3, seed=0):
        gen = torch.Generator().manual_seed(seed)
        x, y = torch.from_numpy(x), torch.from_numpy(y)
        opt = torch.optim.Adam(self.net.parameters(), lr=lr)
        for step in range(1, steps + 1):
            idx = torch.randint(0, len(x), (min(batch_size, len(x)),), generator=gen)
            loss = torch.nn.functional.mse_loss(self.forward(x[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
            if step == 1 or step % max(1, steps // 5) == 0:
                print(f"step {step}: loss {loss.item():.4f}", flush=True)
        return loss.item()

    def reset(self, seed):  # called by difftop.evaluate at every episode start
        pass

    @torch.no_grad()
    def __call__(self, obs):
        x = torch.from_numpy(np.concatenate([obs[k] for k in KEYS]))
        return self.forward(x[None])[0].numpy()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="lift_cube")
    ap.add_argument("--demos", help="demonstration file (default: record --num-demos into <out>/demos.h5)")
    ap.add_argument("--num-demos", type=int, default=50)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--episodes", type=int, help="test episodes (default: the task's eval split)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--results", help="a results directory (difftop bench --out) to add the column to")
    ap.add_argument("--name", default="torch_bc", help="the column's name")
    ap.add_argument("--tiny", action="store_true", help="3 demonstrations, 50 steps, 2 episodes")
    args = ap.parse_args(argv)
    if args.tiny:
        args.num_demos, args.steps, args.episodes = 3, 50, 2
    torch.manual_seed(0)
    torch.set_num_threads(1)
    os.makedirs(args.out, exist_ok=True)
    demos = args.demos
    if demos is None:
        demos = os.path.join(args.out, "demos.h5")
        difftop.record_demos(args.task, args.num_demos, ["state"], demos)
    task, x, y = load_demos(demos)
    print(f"{task}: {len(x)} samples from {demos}")
    policy = TorchBC(x, y.shape[1])
    policy.fit(x, y, args.steps)
    records = difftop.evaluate(policy, task=task, obs="state", episodes=args.episodes, name=args.name,
                               out=os.path.join(args.out, "episodes.jsonl"))
    wins = sum(r["success_once"] for r in records)
    print(f"{args.name} on {task}: success {wins}/{len(records)} (test seeds "
          f"{records[0]['seed']}..{records[-1]['seed']}); wrote {args.out}/episodes.jsonl")
    if args.results:
        print("table:", difftop.add_to_results(args.results, records, entry=args.name))
    return 0


if __name__ == "__main__":
    sys.exit(main())
