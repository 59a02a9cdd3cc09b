"""examples/torch_bc.py runs end to end on a tiny budget: PyTorch BC on h5py-read demonstrations,
evaluated through difftop.evaluate, its records added to a results table."""

import json
import os
import subprocess
import sys

import pytest

from conftest import ROOT

torch = pytest.importorskip("torch")


def test_torch_bc_example(tmp_path):
    out, results = tmp_path / "run", tmp_path / "results"
    env = dict(os.environ)
    r = subprocess.run([sys.executable, str(ROOT / "examples" / "torch_bc.py"), "--tiny", "--out", str(out),
                        "--results", str(results)], env=env, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert [rec["seed"] for rec in records] == [100000, 100001]
    assert list(records[0])[:6] == ["task", "policy", "obs", "seed", "success_once", "success_at_end"]
    assert all(rec["policy"] == "torch_bc" and rec["obs"] == "state" and rec["task"] == "lift_cube" for rec in records)
    assert "lift_cube: " in r.stdout and "success" in r.stdout
    assert "torch_bc (state)" in (results / "table.md").read_text()
