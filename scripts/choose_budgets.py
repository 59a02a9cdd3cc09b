#!/usr/bin/env python3
"""Chooses each policy's training budget from the learning curves of a tuning suite (docs/protocol.md
rule 4) and prints the rule, the per-task plateau steps and the budgets as markdown.

    scripts/choose_budgets.py results/budgets/curves/curves.csv > results/budgets/budgets.md

The rule, applied to the validation success (`success_once`, the suite's in-training evaluations on
validation seeds) of every (task, policy) curve, averaged over training seeds at each step:
  1. smooth: s_i = mean of the evaluations i-2 .. i (the protocol's "last 3"), from the third
     evaluation on (a single early evaluation is too noisy to set a level);
  2. plateau level P = max_i s_i; a curve with P < --min-level learns nothing at any budget here and
     does not set the budget (reported as such);
  3. plateau step = the first step with s_i >= P - --tolerance; a plateau step at the curve's last
     evaluation means the curve was still rising when training stopped (the budget is a lower bound);
  4. the policy's budget = the largest plateau step over the tasks it learns, rounded up to a multiple
     of --round.
Curves of several observation modes (e.g. results/perception) get a budget per (policy, mode).
"""
import argparse
import collections
import csv
import math


def read_curves(path):
    """{(policy, task): [(step, mean success over seeds)]} sorted by step. When the curves hold more than
    one observation mode, each mode is a policy of its own, "<policy> (<obs>)" (a budget per mode)."""
    acc = collections.defaultdict(lambda: collections.defaultdict(list))
    with open(path) as f:
        rows = list(csv.DictReader(f))
    per_obs = len({row.get("obs", "") for row in rows}) > 1
    for row in rows:
        policy = f"{row['policy']} ({row['obs']})" if per_obs else row["policy"]
        acc[(policy, row["task"])][int(row["step"])].append(float(row["success_once"]))
    return {k: sorted((s, sum(v) / len(v)) for s, v in steps.items()) for k, steps in acc.items()}


def plateau(curve, window, tolerance):
    """(plateau level, plateau step, still rising at the end) of one curve."""
    w = min(window, len(curve))
    smoothed = [sum(v for _, v in curve[i - w + 1:i + 1]) / w for i in range(w - 1, len(curve))]
    level = max(smoothed)
    first = next(i for i, s in enumerate(smoothed) if s >= level - tolerance)
    return level, curve[first + w - 1][0], first == len(smoothed) - 1


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("curves_csv")
    ap.add_argument("--window", type=int, default=3)
    ap.add_argument("--tolerance", type=float, default=0.05)
    ap.add_argument("--min-level", type=float, default=0.2)
    ap.add_argument("--round", type=int, default=1000)
    args = ap.parse_args()
    curves = read_curves(args.curves_csv)
    policies = sorted({p for p, _ in curves})
    tasks = sorted({t for _, t in curves})
    print(f"# Budgets from `{args.curves_csv}`\n")
    print(f"Rule (scripts/choose_budgets.py): validation success smoothed over {args.window} evaluations; "
          f"plateau step = the first step within {args.tolerance} of the curve's maximum; curves whose "
          f"maximum is below {args.min_level} do not set a budget; budget = the largest plateau step over "
          f"the tasks the policy learns, rounded up to a multiple of {args.round}. `(rising)`: the plateau "
          f"is the last evaluation, so the curve had not flattened when training stopped.\n")
    print("| policy | " + " | ".join(tasks) + " | budget |")
    print("|---|" + "---|" * (len(tasks) + 1))
    for p in policies:
        cells, steps = [], []
        for t in tasks:
            if (p, t) not in curves:
                cells.append("")
                continue
            level, step, rising = plateau(curves[(p, t)], args.window, args.tolerance)
            last = curves[(p, t)][-1][0]
            if level < args.min_level:
                cells.append(f"not learned (max {level:.2f} in {last} steps)")
                continue
            steps.append(step)
            cells.append(f"{step} (level {level:.2f}{', rising' if rising else ''})")
        budget = str(int(math.ceil(max(steps) / args.round) * args.round)) if steps else "none"
        print(f"| {p} | " + " | ".join(cells) + f" | {budget} |")


if __name__ == "__main__":
    main()
