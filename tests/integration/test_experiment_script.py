"""scripts/experiment.sh: the resumable train → export → evaluate → report chain behind `make demo`."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "experiment.sh"
BIN = Path(sys.executable).parent
ENV = dict(os.environ, OMP_NUM_THREADS="1", BIN=str(BIN), N_SCORE="6", SHUFFLES="2")
pytestmark = pytest.mark.xdist_group("experiment_script")


def sh(*args, cwd):
    p = subprocess.run([str(SCRIPT), *map(str, args)], capture_output=True, text=True, env=ENV, cwd=cwd, timeout=600)
    return p


@pytest.fixture(scope="module")
def done(tmp_path_factory, tiny_dataset):
    root = tmp_path_factory.mktemp("experiment")
    data = root / "data"
    tiny_dataset(data, steps=20, seed=1)
    run = root / "run"
    first = sh(data, run, "experiment=smoke", "trainer.max_steps=10", cwd=root)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    return {"root": root, "data": data, "run": run, "first": first}


def test_every_stage_writes_its_output(done):
    run = done["run"]
    for f in ("checkpoints/last.ckpt", "acts.h5", "eval/decoding_error.csv", "eval/training_curves.png",
              "report/report.html", "report/scores.parquet", "report/summary.json", "report/headline.txt",
              "snapshots/step_00000000.npz"):
        assert (run / f).is_file(), f
    out = done["first"].stdout
    # the wall time of each stage that ran, in whole seconds, then the report's path last
    import re

    line = next(ln for ln in out.splitlines() if ln.startswith("== wall time per stage: "))
    timed = re.findall(r"([\w-]+) (\d+) s", line)
    assert [name for name, _ in timed] == ["slgcm-train", "slgcm-export", "slgcm-eval", "gridstats"]
    assert all(0 <= int(sec) < 600 for _, sec in timed)
    # each stage is printed as the package CLI call a user could run by hand
    for tool in ("slgcm-train", "slgcm-export", "slgcm-eval", "gridstats report"):
        assert f"{tool} " in out
    assert out.rstrip().endswith(f"report: {run}/report/report.html")


def test_headline_agrees_with_the_files_it_summarises(done):
    run = done["run"]
    s = json.loads((run / "report" / "summary.json").read_text())
    t = pq.read_table(run / "report" / "scores.parquet")
    s60, bar = np.asarray(t["score_60"]), np.asarray(t["grid_threshold"])
    assert s["n_units"] == 32 and s["n_above_null_grid"] == int((s60 >= bar).sum())
    # the nulls: the untrained network (step-0 snapshot) and random mixtures of the targets; 2 shuffles as asked
    assert [Path(f).name for f in s["null_files"]] == ["step_00000000.npz", "target_null.h5"]
    assert s["n_shuffles"] == 2
    with h5py.File(run / "target_null.h5") as f:
        assert f["activations"].shape == (6, 20, 32) and f["null"][()].decode() == "target_mixture"
    with h5py.File(run / "acts.h5") as f:
        assert f["activations"].shape[0] == 6  # N_SCORE trajectories
        err = np.linalg.norm(f["decoded_positions"][()] - f["positions"][()], axis=-1) * 100
    assert s["median_decoding_error_cm"] == pytest.approx(float(np.median(err)), rel=1e-5)


def test_results_table_reports_the_run_s_own_numbers(done):
    run = done["run"]
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "results_table.py"), str(run), str(done["root"])],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    header, _, mine, unfinished = p.stdout.strip().splitlines()
    cells = [c.strip() for c in mine.strip("|").split("|")]
    s = json.loads((run / "report" / "summary.json").read_text())
    import torch

    steps = torch.load(run / "checkpoints" / "last.ckpt", weights_only=False)["global_step"]
    assert cells[:4] == ["run", f"{steps:,}", f"{s['top_score_60']:.2f}",
                         f"{s['n_above_null_grid']} ({100 * s['frac_above_null_grid']:.1f}%)"]
    with open(run / "eval" / "decoding_error.csv") as f:
        first = float(f.readlines()[1].split(",")[1])
    assert cells[-1].split(" / ")[0] == f"{first:.0f}"
    assert "not finished" in unfinished  # a directory without a report is listed, not skipped
    bad = subprocess.run([sys.executable, str(ROOT / "scripts" / "results_table.py"), str(run / "nope")],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1


def test_compare_runs_draws_a_figure_and_refuses_a_run_without_evaluation(done, tmp_path):
    script, run = str(ROOT / "scripts" / "compare_runs.py"), done["run"]
    out = tmp_path / "cmp.png"
    p = subprocess.run([sys.executable, script, "--out", str(out), f"{run}=smoke", str(run)], capture_output=True,
                       text=True)  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 5000
    bad = subprocess.run([sys.executable, script, "--out", str(out), str(done["root"])], capture_output=True,
                         text=True)  # fmt: skip
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "decoding_error.csv" in bad.stderr


def test_rerun_skips_finished_stages_and_longer_training_resumes(done):
    run, data, root = done["run"], done["data"], done["root"]
    before = {f: (run / f).stat().st_mtime_ns for f in ("checkpoints/last.ckpt", "acts.h5", "report/report.html")}
    again = sh(data, run, "experiment=smoke", "trainer.max_steps=10", cwd=root)
    assert again.returncode == 0, again.stderr[-2000:]
    assert "train: done already" in again.stdout and "export: up to date" in again.stdout
    assert "slgcm-train " not in again.stdout
    assert {f: (run / f).stat().st_mtime_ns for f in before} == before
    assert "top 60° gridness" in again.stdout  # the headline is shown again
    assert again.stdout.rstrip().endswith(f"report: {run}/report/report.html")
    longer = sh(data, run, "experiment=smoke", "trainer.max_steps=14", cwd=root)
    assert longer.returncode == 0, longer.stderr[-2000:]
    assert "ckpt_path=" in longer.stdout  # continued from last.ckpt, not restarted
    import torch

    assert torch.load(run / "checkpoints" / "last.ckpt", weights_only=False)["global_step"] == 14
    # the log of the first 10 steps survived the resume (logged every 5 steps: steps 4, 9, then 14 is not reached)
    with open(run / "csv" / "metrics.csv") as f:
        logged = sorted(int(r["step"]) for r in csv.DictReader(f) if r.get("train/loss"))
    assert logged == [4, 9]
    assert (run / "acts.h5").stat().st_mtime_ns > before["acts.h5"]


def test_missing_dataset_is_one_line(tmp_path):
    p = sh(tmp_path / "nothing", tmp_path / "run", cwd=tmp_path)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "run trajgen generate first" in p.stderr
