"""Policies from Python: training by name, loading, acting, and evaluation of C++ policies and of Python
callables through the same evaluation code (apps/evaluate.h), into the same records."""

import json
import subprocess

import numpy as np
import pytest

import difftop
from conftest import difftop_executable


def strip_timing(records):
    return [{k: v for k, v in r.items() if k != "ms_per_action"} for r in records]


def test_registries():
    assert {"bc", "bc_rnn", "residual", "ibc", "diffusion", "difftop"} <= set(difftop.policies())
    assert {"lift_cube", "push_t", "stack_cube", "peg_insertion", "open_drawer"} <= set(difftop.tasks())


def test_load_act(tiny_bc):
    p = difftop.load_policy(tiny_bc)
    assert (p.kind, p.observation_mode, p.task, p.action_dim) == ("bc", "state", "lift_cube", 5)
    env = difftop.make("lift_cube", obs=[p.observation_mode])
    obs, _ = env.reset(seed=100000)
    p.reset(100000)
    a = p.act(obs)
    assert a.shape == (5,) and a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
    p.reset(100000)
    assert np.array_equal(p.act(obs), a)  # a pure function of (weights, seed, observations)


def test_evaluate_equals_the_cli(tiny_bc, tmp_path):
    """difftop.evaluate of a loaded policy writes exactly what `difftop eval` writes."""
    out = tmp_path / "py.jsonl"
    records = difftop.evaluate(difftop.load_policy(tiny_bc), episodes=2, out=str(out))
    cli = tmp_path / "cli.jsonl"
    subprocess.run([difftop_executable(), "eval", "--checkpoint", tiny_bc, "--episodes", "2", "--out", str(cli),
                    "--threads", "1"], check=True, capture_output=True)
    from_cli = [json.loads(line) for line in cli.read_text().splitlines()]
    from_file = [json.loads(line) for line in out.read_text().splitlines()]
    assert strip_timing(records) == strip_timing(from_cli) == strip_timing(from_file)
    assert [r["seed"] for r in records] == [100000, 100001]  # the task's test seeds


def test_callable_is_evaluated_like_a_cpp_policy(tiny_bc):
    """A Python callable wrapping the C++ policy gets the same episodes as the policy itself: same seeds,
    same observations, same records (but its name)."""
    p = difftop.load_policy(tiny_bc)
    direct = difftop.evaluate(p, episodes=2)

    class Wrapped:
        def __init__(self):
            self.resets = []

        def reset(self, seed):
            self.resets.append(seed)
            p.reset(seed)

        def __call__(self, obs):
            assert set(obs) == {"agent_pos", "object"}
            return p.act(obs)

    w = Wrapped()
    via_python = difftop.evaluate(w, task="lift_cube", obs="state", episodes=2, name="wrapped_bc")
    assert w.resets == [100000, 100001]
    assert all(r["policy"] == "wrapped_bc" for r in via_python)
    for a, b in zip(strip_timing(direct), strip_timing(via_python)):
        a.pop("policy"), b.pop("policy")
        assert a == b


def test_validation_split_and_seed_checks():
    zero = lambda obs: np.zeros(5, np.float32)  # noqa: E731
    records = difftop.evaluate(zero, task="lift_cube", episodes=1, split="validation")
    assert records[0]["seed"] == difftop.task_info("lift_cube")["validation_seeds"][0]
    with pytest.raises(difftop.ConfigError, match="split"):
        difftop.evaluate(zero, task="lift_cube", episodes=1, split="train")


def test_bench_and_a_python_row(tmp_path, tiny_bc):
    """difftop.bench runs a suite; a Python policy's records join its table as a column."""
    from conftest import TINY_BC

    suite = tmp_path / "suite.yaml"
    suite.write_text("name: py\ntasks: [{task: lift_cube}]\nobservations: [state]\nseeds: [0]\ndemos: 4\n"
                     f"eval_episodes: 2\nvideos: 0\npolicies:\n  - {{name: bc, config: {TINY_BC}}}\n")
    out = tmp_path / "out"
    s = difftop.bench(str(suite), str(out), workers=1, threads=1, progress=False)
    assert (s["cells"], s["ok"], s["failed"]) == (1, 1, 0)
    bench_seeds = [json.loads(line)["seed"] for line in (out / "episodes.jsonl").read_text().splitlines()]
    zero = lambda obs: np.zeros(5, np.float32)  # noqa: E731
    records = difftop.evaluate(zero, task="lift_cube", episodes=2, name="zero_action")
    assert [r["seed"] for r in records] == bench_seeds  # the same test seeds
    table = difftop.add_to_results(str(out), records, entry="zero_action")
    text = open(table).read()
    assert "zero_action (state)" in text and "bc (state)" in text
    lines = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert [ln["policy"] for ln in lines] == ["bc", "bc", "zero_action", "zero_action"]
    difftop.add_to_results(str(out), records, entry="zero_action")  # adding again replaces
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 4
