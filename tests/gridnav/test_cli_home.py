"""``gridnav home`` end to end on the fixture checkpoint, its resume, and its bad input (one line, exit 2)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

# one worker trains the fixture network (conftest) and runs every test that needs it
pytestmark = pytest.mark.xdist_group("gridnav")

BIN = Path(sys.executable).parent
ENV_2M = json.dumps({"arena": {"side_m": 2.0}, "start_half_width_m": 0.4})  # the fixture network's 2 m square
SMALL = ["--env-config", ENV_2M, "--trials", "2", "--outbound", "1,2", "--noise", "0", "--max-steps", "60",
         "--readout-steps", "20", "--probe-outbound", "2"]


def _home(*args, env=None):
    return subprocess.run([str(BIN / "gridnav"), "home", *map(str, args)], capture_output=True, text=True,
                          env={"OMP_NUM_THREADS": "1", **(env or {}), "PATH": str(BIN)})


@pytest.fixture(scope="module")
def run(tmp_path_factory, checkpoint, dataset):
    out = tmp_path_factory.mktemp("home") / "out"
    p = _home(checkpoint, "--data", dataset, "--out", out, *SMALL, "--probes", "fake_goal,lesion_top,lesion_random")
    assert p.returncode == 0, p.stderr
    return out, p


def test_home_writes_one_row_per_trial_and_estimator(run):
    out, p = run
    assert p.stdout.strip() == str(out / "homing.parquet")
    table = pq.read_table(out / "homing.parquet")
    cols = table.to_pydict()
    # 2 trials x (2 outbound x 5 estimators + the fake goal's 4 + two lesions' 2 each)
    assert table.num_rows == 2 * (2 * 5 + 4 + 2 * 2)
    assert set(cols["estimator"]) == {"oracle", "odometry", "place", "readout", "untrained"}
    assert set(cols["probe"]) == {"none", "fake_goal", "lesion_top", "lesion_random"}
    oracle = [d for d, e in zip(cols["final_distance_m"], cols["estimator"], strict=True) if e == "oracle"]
    assert max(oracle) < 0.45  # the arrival radius plus a step: every oracle return arrives
    meta = json.loads(table.schema.metadata[b"gridnav"])
    (net,) = meta["networks"]  # named after the checkpoint's run folder
    assert meta["config"]["seed"] == 0 and meta["networks"][net]["seed"] == 7 and set(cols["network"]) == {net}
    assert meta["readouts"][net]["training"]["steps"] == 20 and "torch" in meta["versions"]
    for name in ("summary.md", "summary.json", "error_vs_outbound.png", "paths.png", "probes.png",
                 *(f"networks/{net}/{f}" for f in ("step.pt", "untrained.pt", "acts.h5", "scores.parquet",
                                                   "readout.pt"))):
        assert (out / name).is_file(), name
    assert "| none | 0 | 2 | oracle | 2 |" in (out / "summary.md").read_text()


def test_home_resumes_and_refuses_another_config(run, checkpoint, dataset):
    out, _ = run
    before = pq.read_table(out / "homing.parquet")
    (last,) = (out / "parts").glob("*__noise0__out2__none.parquet")
    last.unlink()  # as if interrupted before that condition
    (out / "homing.parquet").unlink()
    p = _home(checkpoint, "--data", dataset, "--out", out, *SMALL, "--probes", "fake_goal,lesion_top,lesion_random")
    assert p.returncode == 0, p.stderr
    assert "resuming, 4 of 5 conditions" in p.stderr
    assert pq.read_table(out / "homing.parquet").equals(before)
    p = _home(checkpoint, "--out", out, *SMALL[:-2], "--readout-steps", "21")
    assert p.returncode == 2 and p.stderr.count("\n") == 1
    assert "another run's config.json there" in p.stderr


@pytest.mark.parametrize("extra,msg", [
    (["--env", "trajgen/NoSuchArena-v0"], "expected a registered Gymnasium environment id"),
    (["--outbound", "0"], "expected outbound lengths of at least one control step (0.05 m)"),
    (["--outbound", "5000"], "and at most 1000 m, got 5000"),
    (["--env-config", "{oops"], "expected --env-config as a JSON object"),
    (["--env-config", json.dumps({"arena": {"side_m": 6.4}})], "expected an environment whose arena is"),
    (["--probes", "dance"], "expected probes among fake_goal, lesion_top, lesion_random"),
    (["--outbound", "5,5"], "expected distinct outbound lengths, got 5.0, 5.0"),
    (["--noise", "-1"], "expected noise scales >= 0"),
    (["--probes", "lesion_top"], "expected a score table for the lesion probes, got none for net"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, step_file, capsys, extra, msg):
    from gridnav.cli import main

    folder = tmp_path / "net"
    folder.mkdir()
    shutil.copy(step_file, folder / "step.pt")
    args = [folder, "--out", tmp_path / "out", "--env-config", ENV_2M, "--trials", "1", *extra]
    with pytest.raises(SystemExit) as exit_:  # in this process: the console script's own path is tested below
        main(["home", *map(str, args)])
    err = capsys.readouterr().err
    assert exit_.value.code == 2, err
    assert "Traceback" not in err and err.count("\n") == 1, err
    assert err.startswith("gridnav: error: expected") and msg in err, err
    assert not (tmp_path / "out" / "homing.parquet").exists()


def test_an_export_of_another_version_is_refused(tmp_path, step_file):
    import torch

    extra = {"meta.json": ""}
    module = torch.jit.load(str(step_file), _extra_files=extra)
    header = dict(json.loads(extra["meta.json"]), version=2)
    (tmp_path / "net").mkdir()
    torch.jit.save(module, str(tmp_path / "net" / "step.pt"), _extra_files={"meta.json": json.dumps(header)})
    p = _home(tmp_path / "net", "--out", tmp_path / "out", "--env-config", ENV_2M)
    assert p.returncode == 2 and "expected step-function format version 1, got 2" in p.stderr


def test_a_rerun_resumes_whatever_its_workers():
    from gridnav.run import _identity

    record = {"config": {"seed": 0, "workers": 1, "trials": 3},
              "networks": {"a": {"step": "x/step.pt", "step_sha256": "ab", "seed": 7, "global_step": 20,
                                 "velocity_input": "egocentric", "untrained": None, "acts": "x/acts.h5",
                                 "scores": None}}}
    moved = {"config": {**record["config"], "workers": 2},
             "networks": {"a": {**record["networks"]["a"], "step": "/abs/x/step.pt", "acts": "/abs/x/acts.h5"}}}
    assert _identity(moved) == _identity(record)
    other = {**record, "config": {**record["config"], "trials": 4}}
    retrained = {**record, "networks": {"a": {**record["networks"]["a"], "step_sha256": "cd"}}}
    assert _identity(other) != _identity(record) and _identity(retrained) != _identity(record)
