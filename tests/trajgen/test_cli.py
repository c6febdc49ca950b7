import json
import re
import subprocess
import sys

import pytest

from trajgen.dataset import load_manifest

CLI = [sys.executable, "-m", "trajgen"]


def run(*args, check_rc=None):
    p = subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=300)
    if check_rc is not None:
        assert p.returncode == check_rc, p.stderr
    return p


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "ds"
    run("generate", "--out", out, "--backend", "kinematic", "--shards", 4, "--per-shard", 5, "--steps", 12, "-q", check_rc=0)
    return out


def test_generate_info_validate_card(dataset):
    m = load_manifest(dataset)
    assert m["T"] == 12 and len(m["shards"]) == 4 and m["config"]["per_shard"] == 5
    info = run("info", dataset, check_rc=0).stdout
    assert re.search(r"split +train +3 shards +15 trajectories", info) and "coverage     CV" in info
    assert run("validate", dataset, check_rc=0).stdout.startswith("OK 4 shards verified")
    (dataset / "README.md").unlink()
    run("card", dataset, check_rc=0)
    assert (dataset / "README.md").read_text().startswith("---\nlicense: mit")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--shards", "0"], "n_shards: expected a positive value, got 0"),
        (["--per-shard", "-2"], "per_shard: expected a positive value, got -2"),
        (["--format", "csv"], "format: expected 'parquet' or 'hdf5', got 'csv'"),
        (["--train-fraction", "2"], "train_fraction: expected a value in [0, 1], got 2.0"),
        (["--set", "env.robot.speed=1"], "unknown config key 'env.robot.speed'"),
        (["--shard-range", "5:2"], "--shard-range: expected 0 <= A < B <= 100"),
        (["--workers", "0"], "--workers: expected a positive integer, got 0"),
        (["--shards", "x"], "Invalid value for '--shards'"),
        (["--set", "n_shards=2.5"], "n_shards: expected an integer, got 2.5"),
        (["--set", "per_shard=1e3"], "per_shard: expected an integer, got 1000.0"),
        (["--set", "env.dt_s=abc"], "dt_s: expected a number, got 'abc'"),
        (["--set", "env.arena=3"], "arena: expected a section"),
        (["--dt", "inf"], "dt_s: expected a finite number, got inf"),
        (["--speed", "nan"], "forward_speed_mps: expected a finite number, got nan"),
        (["--set", "seed=true"], "seed: expected an integer, got True"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, message):
    p = run("generate", "--out", tmp_path / "new", "--backend", "kinematic", *args)
    assert p.returncode == 2, p.stderr  # invalid input, whether typer or trajgen found it
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("trajgen: error:") and message in lines[0], p.stderr
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "new").exists()  # nothing was written


def test_an_existing_file_as_out_is_one_line(tmp_path):
    target = tmp_path / "file.txt"
    target.write_text("keep me")
    p = run("generate", "--out", target, "--backend", "kinematic")
    assert p.returncode == 2 and p.stderr.strip() == f"trajgen: error: --out {target} is a file; expected a folder for the dataset"
    assert target.read_text() == "keep me"


def test_corrupted_saved_config_and_manifest_are_one_line(tmp_path, dataset):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(dataset, copy)
    (copy / "_shards" / "config.json").write_text("{oops")
    p = run("manifest", copy)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "is corrupted" in p.stderr
    m = json.loads((copy / "manifest.json").read_text())
    del m["coverage"]
    (copy / "manifest.json").write_text(json.dumps(m))
    for cmd in ("info", "validate", "card"):
        p = run(cmd, copy)
        assert p.returncode == 2 and "lacks the key(s) coverage" in p.stderr and "Traceback" not in p.stderr


def _content(folder):
    """Every file's bytes, but the folder lock's (it records its latest holder, whoever that was)."""
    return {p: p.read_bytes() for p in folder.rglob("*") if p.is_file() and p.name != ".trajgen.lock"}


def test_existing_dataset_is_not_damaged_by_a_conflicting_run(dataset):
    before = _content(dataset)
    p = run("generate", "--out", dataset, "--backend", "kinematic", "--shards", 4, "--per-shard", 5, "--seed", 9)
    assert p.returncode == 2 and "already holds another dataset" in p.stderr
    assert _content(dataset) == before


def test_validate_fails_on_a_corrupted_shard_and_names_it(tmp_path):
    out = tmp_path / "ds"
    run("generate", "--out", out, "--backend", "kinematic", "--shards", 3, "--per-shard", 2, "--steps", 5, "-q", check_rc=0)
    m = json.loads((out / "manifest.json").read_text())
    bad = out / m["shards"][2]["path"]
    bad.write_bytes(bad.read_bytes()[:-10])
    p = run("validate", out)
    assert p.returncode == 1  # bad shards found: validate's own verdict, not invalid input
    assert f"BAD {m['shards'][2]['path']}: sha256 mismatch" in p.stderr
    assert "1 bad shard(s)" in p.stderr


def test_cluster_style_ranges_then_manifest(tmp_path):
    out = tmp_path / "ds"
    common = ["--out", out, "--backend", "kinematic", "--shards", 4, "--per-shard", 2, "--steps", 5, "-q"]
    first = run("generate", *common, "--shard-range", "0:2", check_rc=0)
    assert "run: trajgen manifest" in first.stderr and not (out / "manifest.json").exists()
    run("generate", *common, "--shard-range", "2:4", check_rc=0)
    run("manifest", out, check_rc=0)
    assert len(load_manifest(out)["shards"]) == 4


def test_missing_dataset_is_a_clear_error(tmp_path):
    p = run("info", tmp_path / "nothing")
    assert p.returncode == 2 and p.stderr.strip() == (
        f"trajgen: error: expected a dataset folder, got {tmp_path / 'nothing'} which does not exist"
    )
    (tmp_path / "empty").mkdir()
    p = run("info", tmp_path / "empty")
    assert p.returncode == 2 and p.stderr.strip() == (
        f"trajgen: error: {tmp_path / 'empty'} has no manifest.json: not a finished trajgen dataset "
        "(rerun `trajgen generate`)"
    )
    (tmp_path / "file").write_text("x")
    for cmd in ("info", "validate", "card", "manifest"):
        p = run(cmd, tmp_path / "file")
        assert p.returncode == 2 and p.stderr.strip() == (
            f"trajgen: error: expected a dataset folder, got {tmp_path / 'file'} which is a file"
        ), (cmd, p.stderr)


def test_help_explains_the_options():
    out = run("generate", "--help", check_rc=0).stdout
    for word in ("--shard-range", "--workers", "--backend", "m/s", "seconds", "Exit status: 0 ok, 1 runtime failure"):
        assert word in out
    from trajgen.cli import app

    for command in app.registered_commands:  # every command documents its exit status
        assert command.epilog and command.epilog.startswith("Exit status: 0 "), command.name


def test_config_file_and_set_overrides(tmp_path):
    cfg = json.loads(run("config", check_rc=0).stdout)
    assert cfg["n_shards"] == 100 and cfg["env"]["dt_s"] == 0.2 and cfg["env"]["physics"]["timestep_s"] == 1 / 30
    cfg["env"]["backend"] = "kinematic"
    cfg["env"]["n_steps"] = 7
    cfg["n_shards"], cfg["per_shard"] = 2, 3
    path = tmp_path / "cfg.json"
    path.write_text(json.dumps(cfg))
    out = tmp_path / "ds"
    run("generate", "--out", out, "--config", path, "--set", "env.policy.margin_m=0.6", "--seed", 4, "-q", check_rc=0)
    m = load_manifest(out)
    assert m["T"] == 7 and m["seed"] == 4 and m["config"]["env"]["policy"]["margin_m"] == 0.6
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    p = run("generate", "--out", tmp_path / "x", "--config", bad)
    assert p.returncode == 2 and "is not valid JSON" in p.stderr


def test_info_prints_the_full_config(dataset):
    cfg = json.loads(run("info", dataset, "--config", check_rc=0).stdout)
    assert cfg == load_manifest(dataset)["config"]
