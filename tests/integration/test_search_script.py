"""scripts/search.sh: a Hydra multirun over configs/lever/, every job scored by experiment.sh on whole trajectories
and on their 20-step windows (against an untrained network exported the same way), and one table sorted by the
objective (the strict grid units on the windows)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
ENV = dict(os.environ, BIN=str(BIN), N_SCORE="4", SHUFFLES="2")
pytestmark = pytest.mark.xdist_group("search_script")


@pytest.fixture(scope="module")
def sweep(tmp_path_factory, tiny_dataset):
    root = tmp_path_factory.mktemp("search")
    data = root / "data"
    tiny_dataset(data, steps=40, seed=2)
    out = root / "sweep"
    p = subprocess.run([str(ROOT / "scripts" / "search.sh"), str(data), "experiment=smoke", "lever=fast,windows",
                        "trainer.max_steps=6", "data.batch_size=4", "hydra/launcher=basic",
                        f"hydra.sweep.dir={out}"], capture_output=True, text=True, env=ENV, cwd=root, timeout=600)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return {"out": out, "stdout": p.stdout}


def test_each_job_is_scored_on_whole_trajectories_and_on_their_windows(sweep):
    out = sweep["out"]
    assert sorted(d.name for d in out.iterdir() if d.is_dir()) == ["fast-s0", "windows-s0"]
    for job in ("fast-s0", "windows-s0"):
        with h5py.File(out / job / "acts-w20.h5") as f:
            # 4 trajectories of 40 steps as 2 windows of 20 each
            assert f["activations"].shape[:2] == (8, 20) and int(f["window_steps"][()]) == 20
        with h5py.File(out / job / "untrained-w20.h5") as f:
            assert f["activations"].shape[:2] == (8, 20) and int(f["global_step"][()]) == 0
        with h5py.File(out / job / "acts.h5") as f:
            assert f["activations"].shape[:2] == (4, 40) and "window_steps" not in f
        s = json.loads((out / job / "report-w20" / "summary.json").read_text())
        assert [Path(f).name for f in s["null_files"]] == ["untrained-w20.h5", "target_null-w20.h5"]
        s = json.loads((out / job / "report" / "summary.json").read_text())
        assert [Path(f).name for f in s["null_files"]] == ["step_00000000.npz", "target_null.h5"]
    assert "train: skipped (TRAIN=0" in sweep["stdout"]


def test_the_table_is_sorted_by_the_objective_and_names_each_job_s_overrides(sweep):
    lines = (sweep["out"] / "table.md").read_text().strip().splitlines()
    assert lines[0].startswith("| run | steps |") and "overrides" in lines[0] and len(lines) == 4
    rows = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[2:]]
    objective = [int(r[10].split()[0].strip("*")) for r in rows]
    assert objective == sorted(objective, reverse=True)
    by_name = {r[0]: r for r in rows}
    assert set(by_name) == {"fast-s0", "windows-s0"} and by_name["fast-s0"][1] == "6"
    for name, r in by_name.items():
        assert f"lever={name[:-3]}" in r[-1] and "experiment=smoke" in r[-1] and "data.root" not in r[-1]
        whole = json.loads((sweep["out"] / name / "report" / "summary.json").read_text())
        windows = json.loads((sweep["out"] / name / "report-w20" / "summary.json").read_text())
        assert int(r[5]) == whole["n_grid"]
        assert r[10] == f"**{windows['n_grid']}** ({windows['n_above_null_grid']})"


def test_train_0_without_a_checkpoint_is_one_line(tmp_path, sweep):
    data = sweep["out"].parent / "data"
    p = subprocess.run([str(ROOT / "scripts" / "experiment.sh"), str(data), str(tmp_path / "none")],
                       capture_output=True, text=True, env=dict(ENV, TRAIN="0"))
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "TRAIN=0" in p.stderr
