#!/usr/bin/env python3
"""env.step from Python beside the C++ control step (bench/env_bench.cc, control_step/*): the same task
configs, actions and reset rule, timed in the same command, alternately (C++, Python, C++, Python ...),
the minimum of each taken, in wall time and in CPU time of the stepping thread (the renderer's
llvmpipe threads not counted, as Google Benchmark's CPU column). Goal (issue 18): Python within 10% of C++.

    PYTHONPATH=build/python /usr/bin/python3 bench/env_step_bench.py --out results/bench/python_env_step
    (--repetitions 5 --min-time 2: what the committed results used; --bench build/difftop_bench)

Writes <out>.json (every repetition) and <out>.md (the table). One core: run it on an idle machine.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

import difftop

# name -> (observation modes, camera width, point count): bench/env_bench.cc's BenchConfig(width, 1024).
CONFIGS = {
    "state": (["state"], 84),
    "rgb_84x84": (["rgb"], 84),
    "rgbd_84x84_pointcloud_1024": (["rgb", "pointcloud"], 84),
    "rgbd_128x128_pointcloud_1024": (["rgb", "pointcloud"], 128),
}


def python_step_ms(modes, width, min_time_s):
    """Mean ms of env.step (wall, and CPU of the calling thread), ControlStep's loop: a slow circle of the
    gripper, reset (untimed) before the horizon runs out."""
    env = difftop.make("lift_cube", obs=modes, set=[f"task.cameras.front.width={width}",
                                                    f"task.cameras.front.height={width}",
                                                    "task.pointcloud.num_points=1024"])
    horizon = env.horizon_steps
    actions = np.zeros((horizon, env.action_space.shape[0]), np.float32)
    for t in range(horizon):
        actions[t, 0] = 0.3 * math.cos(0.2 * t)
        actions[t, 1] = 0.3 * math.sin(0.2 * t)
    env.reset(seed=0)
    step, clock, cpu_clock = env.step, time.perf_counter, time.thread_time
    t, steps, spent, cpu = 0, 0, 0.0, 0.0
    while spent < min_time_s or steps < 100:
        t0, c0 = clock(), cpu_clock()
        _, _, terminated, truncated, _ = step(actions[t])
        spent += clock() - t0
        cpu += cpu_clock() - c0
        steps += 1
        t += 1
        if terminated or truncated or t >= horizon - 1:
            env.reset(seed=t)
            t = 0
    return 1e3 * spent / steps, 1e3 * cpu / steps


def cpp_step_ms(bench, min_time_s):
    """control_step/* of difftop_bench: (real, CPU) time per iteration, ms."""
    r = subprocess.run([bench, "--benchmark_filter=control_step/", "--benchmark_format=json",
                        f"--benchmark_min_time={min_time_s}"], capture_output=True, text=True, check=True)
    rows = json.loads(r.stdout)["benchmarks"]
    return {b["name"].split("/", 1)[1]: (b["real_time"], b["cpu_time"]) for b in rows}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bench", default=os.path.join(os.path.dirname(__file__), "..", "build", "difftop_bench"))
    ap.add_argument("--repetitions", type=int, default=5)
    ap.add_argument("--min-time", type=float, default=2.0, help="seconds per measurement")
    ap.add_argument("--out", help="write <out>.json and <out>.md")
    args = ap.parse_args()
    runs = {"cpp": {k: [] for k in CONFIGS}, "python": {k: [] for k in CONFIGS}}
    for rep in range(args.repetitions):
        for name, ms in cpp_step_ms(args.bench, args.min_time).items():
            if name in runs["cpp"]:
                runs["cpp"][name].append(ms)
        for name, (modes, width) in CONFIGS.items():
            runs["python"][name].append(python_step_ms(modes, width, args.min_time))
        print(f"repetition {rep + 1}/{args.repetitions} done", file=sys.stderr, flush=True)
    lines = ["| control step (lift_cube) | C++ wall ms | Python env.step wall ms | Python / C++ (wall) | "
             "C++ CPU ms | Python CPU ms | Python / C++ (CPU) |",
             "|---|---|---|---|---|---|---|"]
    for name in CONFIGS:
        cw, pw = (min(r[0] for r in runs[lang][name]) for lang in ("cpp", "python"))
        cc, pc = (min(r[1] for r in runs[lang][name]) for lang in ("cpp", "python"))
        lines.append(f"| {name} | {cw:.4f} | {pw:.4f} | {pw / cw:.3f} | {cc:.4f} | {pc:.4f} | {pc / cc:.3f} |")
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    header = (f"# bench/env_step_bench.py --repetitions {args.repetitions} --min-time {args.min_time}\n"
              f"# {time.strftime('%Y-%m-%dT%H:%MZ', time.gmtime())}, load average {load}, minimum of the "
              f"repetitions, run alternately C++ / Python; ms per control step\n")
    text = header + "\n".join(lines) + "\n"
    print(text)
    if args.out:
        with open(args.out + ".json", "w") as f:
            json.dump({"repetitions": args.repetitions, "min_time_s": args.min_time, "load_average": load,
                       "ms": runs}, f, indent=1)
        with open(args.out + ".md", "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
