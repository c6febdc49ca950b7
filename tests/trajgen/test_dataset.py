import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from trajgen.config import EnvConfig, replace_path
from trajgen.dataset import finalize, generate, load_manifest, plan_shards, read_shard, validate, write_shard
from trajgen.dataset.generate import make_shard_arrays
from trajgen.dataset.shards import sha256_of
from trajgen.errors import DatasetError


def _all(out: Path, split: str):
    m = load_manifest(out)
    parts = [read_shard(out / s["path"]) for s in m["shards"] if s["split"] == split]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def test_layout_names_counts_and_manifest(tmp_path, small_gen):
    cfg = small_gen(n_shards=10, per_shard=4)
    m = generate(cfg, tmp_path / "ds")["manifest"]
    out = tmp_path / "ds"
    assert sorted(p.name for p in (out / "train").iterdir()) == [f"train-{i:05d}-of-00007.parquet" for i in range(7)]
    assert sorted(p.name for p in (out / "eval").iterdir()) == [f"eval-{i:05d}-of-00003.parquet" for i in range(3)]
    assert m["splits"] == {"train": {"n_shards": 7, "n_trajectories": 28}, "eval": {"n_shards": 3, "n_trajectories": 12}}
    assert m["schema_version"] == 1 and m["T"] == 20 and m["dt"] == 0.2 and m["seed"] == 0
    assert set(m["versions"]) >= {"trajgen", "pybullet", "numpy"}
    assert m["config"]["env"]["backend"] == "kinematic"
    for s in m["shards"]:
        assert sha256_of(out / s["path"]) == s["sha256"]
        assert s["bytes"] == (out / s["path"]).stat().st_size
    ids = np.concatenate([_all(out, "train")["traj_id"], _all(out, "eval")["traj_id"]])
    np.testing.assert_array_equal(np.sort(ids), np.arange(40))
    assert validate(out) == []


def test_parquet_and_hdf5_hold_identical_arrays(tmp_path, small_gen):
    a = generate(small_gen(format="parquet"), tmp_path / "pq")
    b = generate(small_gen(format="hdf5"), tmp_path / "h5")
    assert a["manifest"]["fields"] == b["manifest"]["fields"]
    for split in ("train", "eval"):
        x, y = _all(tmp_path / "pq", split), _all(tmp_path / "h5", split)
        assert x.keys() == y.keys()
        for k in x:
            assert x[k].dtype == y[k].dtype and x[k].tobytes() == y[k].tobytes(), k


def test_parquet_columns_are_fixed_size_lists_readable_without_trajgen(tmp_path, small_gen):
    generate(small_gen(), tmp_path / "ds")
    m = json.loads((tmp_path / "ds" / "manifest.json").read_text())
    t = pq.read_table(tmp_path / "ds" / m["shards"][0]["path"])
    pos = t["target_pos"].combine_chunks().flatten().flatten().to_numpy().reshape(len(t), m["T"], 2)
    np.testing.assert_array_equal(pos, read_shard(tmp_path / "ds" / m["shards"][0]["path"])["target_pos"])
    assert str(t.schema.field("ego_vel").type) == "fixed_size_list<element: fixed_size_list<element: float>[3]>[20]"
    assert t.schema.metadata[b"trajgen.schema_version"] == b"1"


@pytest.mark.parametrize("fmt", ["parquet", "hdf5"])
def test_same_seed_gives_the_same_bytes(tmp_path, small_gen, fmt):
    cfg = small_gen(format=fmt)
    one = generate(cfg, tmp_path / "a")["manifest"]
    two = generate(cfg, tmp_path / "b")["manifest"]
    assert [s["sha256"] for s in one["shards"]] == [s["sha256"] for s in two["shards"]]
    other = generate(replace_path(cfg, "seed", 1), tmp_path / "c")["manifest"]
    assert one["shards"][0]["sha256"] != other["shards"][0]["sha256"]


def test_shard_content_depends_only_on_seed_and_global_index(small_gen):
    a = small_gen(n_shards=5, train_fraction=0.6)
    b = small_gen(n_shards=8, train_fraction=0.5)
    sa, sb = plan_shards(a)[3], plan_shards(b)[3]
    assert (sa.split, sb.split) == ("eval", "train")
    x, y = make_shard_arrays(a, sa), make_shard_arrays(b, sb)
    for k in x:
        np.testing.assert_array_equal(x[k], y[k])


def test_physics_shards_in_parallel_match_serial_bytes(tmp_path):
    from trajgen.config import GenerationConfig

    cfg = GenerationConfig(env=EnvConfig(n_steps=15), n_shards=3, per_shard=2)
    serial = generate(cfg, tmp_path / "s", workers=1)["manifest"]
    parallel = generate(cfg, tmp_path / "p", workers=2)["manifest"]
    assert [s["sha256"] for s in serial["shards"]] == [s["sha256"] for s in parallel["shards"]]
    f = _all(tmp_path / "p", "train")
    assert np.isfinite(f["target_pos"]).all() and np.abs(f["target_pos"]).max() < 3.2


def test_resume_keeps_verified_shards_and_remakes_the_rest(tmp_path, small_gen):
    cfg = small_gen(n_shards=6)
    out = tmp_path / "ds"
    # a cluster-style partial run: shards 0..2 only, so no manifest yet
    r = generate(cfg, out, shard_range="0:3")
    assert r["made"] == 3 and r["manifest"] is None and not (out / "manifest.json").exists()
    # a killed writer leaves only a temporary name behind
    (out / "train" / ".train-00003-of-00004.parquet.tmp-999").write_bytes(b"half a shard")
    # a shard corrupted after it was written is detected and remade
    spec = plan_shards(cfg)[1]
    good = sha256_of(out / spec.path)
    (out / spec.path).write_bytes(b"garbage")
    kept_mtime = (out / plan_shards(cfg)[0].path).stat().st_mtime_ns
    r = generate(cfg, out)
    assert r["made"] == 4 and r["kept"] == 2
    assert (out / plan_shards(cfg)[0].path).stat().st_mtime_ns == kept_mtime
    assert sha256_of(out / spec.path) == good
    assert validate(out) == []
    fresh = generate(cfg, tmp_path / "fresh")["manifest"]
    assert [s["sha256"] for s in fresh["shards"]] == [s["sha256"] for s in r["manifest"]["shards"]]
    again = generate(cfg, out)
    assert again["made"] == 0 and again["kept"] == 6


def test_validate_names_every_bad_shard(tmp_path, small_gen):
    out = tmp_path / "ds"
    m = generate(small_gen(), out)["manifest"]
    first, second = (out / m["shards"][i]["path"] for i in (0, 4))
    data = bytearray(first.read_bytes())
    data[len(data) // 2] ^= 0xFF
    first.write_bytes(bytes(data))
    second.unlink()
    problems = validate(out)
    assert len(problems) == 2
    # 5 shards at the 0.7 train fraction: round(3.5) = 4 train shards, 1 eval shard
    assert problems[0].startswith("train/train-00000-of-00004.parquet: sha256 mismatch")
    assert problems[1] == "eval/eval-00000-of-00001.parquet: missing"


def test_a_folder_with_another_dataset_is_refused_and_untouched(tmp_path, small_gen):
    out = tmp_path / "ds"
    generate(small_gen(), out)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(DatasetError, match="already holds another dataset"):
        generate(small_gen(seed=5), out)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(DatasetError, match="not empty and is not a trajgen dataset"):
        generate(small_gen(), tmp_path / "other")


def test_leftovers_of_another_shard_layout_or_seed_are_refused(tmp_path, small_gen):
    out = tmp_path / "ds"
    generate(small_gen(n_shards=4), out, shard_range="0:2")
    with pytest.raises(DatasetError, match="already holds another dataset"):
        generate(small_gen(n_shards=6), out)  # other shard names: the old files would be mixed in
    out2 = tmp_path / "ds2"
    generate(small_gen(seed=1), out2, shard_range="0:2")
    before = sorted(p.name for p in out2.rglob("*"))
    with pytest.raises(DatasetError, match="already holds another dataset"):
        generate(small_gen(seed=2), out2, shard_range="2:4")
    assert sorted(p.name for p in out2.rglob("*")) == before  # refused before writing anything
    assert generate(small_gen(seed=1), out2)["made"] == 3  # the original dataset still completes


def test_a_crash_before_the_manifest_resumes(tmp_path, small_gen):
    out = tmp_path / "ds"
    cfg = small_gen()
    generate(cfg, out)
    (out / "manifest.json").unlink()  # died after the card, before the manifest
    (out / ".manifest.json.tmp-123").write_text("{")
    r = generate(cfg, out)
    assert r["made"] == 0 and r["kept"] == 5 and (out / "manifest.json").exists()


def test_a_killed_generation_resumes_to_the_same_bytes(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    args = ["--backend", "kinematic", "--shards", "4", "--per-shard", "10000", "--steps", "50", "-q"]
    out = tmp_path / "ds"
    proc = subprocess.Popen([sys.executable, "-m", "trajgen", "generate", "--out", str(out), *args])
    deadline = time.time() + 120
    while not list((out / "_shards").glob("*.parquet.json")) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / "manifest.json").exists()
    subprocess.run([sys.executable, "-m", "trajgen", "generate", "--out", str(out), *args], check=True)
    subprocess.run([sys.executable, "-m", "trajgen", "generate", "--out", str(tmp_path / "fresh"), *args], check=True)
    a, b = load_manifest(out), load_manifest(tmp_path / "fresh")
    assert [s["sha256"] for s in a["shards"]] == [s["sha256"] for s in b["shards"]]
    assert validate(out) == [] and not list(out.rglob(".*tmp*"))


def test_validate_reports_unlisted_and_non_finite_shards(tmp_path, small_gen):
    out = tmp_path / "ds"
    generate(small_gen(), out)
    shutil.copy(out / "train" / "train-00000-of-00004.parquet", out / "train" / "train-00009-of-00010.parquet")
    # a shard whose checksum matches but which holds a NaN (say, written by a buggy external tool)
    m = json.loads((out / "manifest.json").read_text())
    entry = m["shards"][1]
    arrays = read_shard(out / entry["path"])
    arrays["target_pos"] = arrays["target_pos"].copy()  # zero-copy reads are read-only
    arrays["target_pos"][0, 0, 0] = np.nan
    entry["sha256"], entry["bytes"] = write_shard(out / entry["path"], arrays, "parquet", {})
    (out / "manifest.json").write_text(json.dumps(m))
    assert validate(out) == [
        "train/train-00001-of-00004.parquet: non-finite values in target_pos",
        "train/train-00009-of-00010.parquet: not listed in the manifest (a reader globbing the split would read it)",
    ]


def test_manifest_needs_every_shard(tmp_path, small_gen):
    cfg = small_gen()
    generate(cfg, tmp_path / "ds", shard_range="0:2")
    with pytest.raises(DatasetError, match="3 shard\\(s\\) missing or corrupted, e.g. train/train-00002"):
        finalize(tmp_path / "ds", cfg)


def test_unknown_schema_version_is_refused(tmp_path, small_gen):
    out = tmp_path / "ds"
    generate(small_gen(), out)
    m = json.loads((out / "manifest.json").read_text())
    m["schema_version"] = 99
    (out / "manifest.json").write_text(json.dumps(m))
    with pytest.raises(DatasetError, match="expected schema_version 1 or 2, got 99"):
        load_manifest(out)


def test_noise_fields_are_written_and_declared(tmp_path, small_gen):
    env = EnvConfig(backend="kinematic", n_steps=10)
    cfg = replace_path(small_gen(env=env), "env.noise.enabled", True)
    m = generate(cfg, tmp_path / "ds")["manifest"]
    f = _all(tmp_path / "ds", "train")
    for name in ("odom_pos", "odom_hd", "odom_lin_vel", "odom_ang_vel", "odom_ego_vel"):
        assert name in m["fields"] and name in f
    assert "applied_cmd_ang" not in m["fields"] and "applied_cmd_ang" not in f
    assert not np.array_equal(f["odom_lin_vel"], f["lin_vel"])


def test_latency_alone_records_the_applied_commands(tmp_path, small_gen):
    cfg = replace_path(small_gen(), "env.noise.latency_steps", 2)
    m = generate(cfg, tmp_path / "ds")["manifest"]
    f = _all(tmp_path / "ds", "train")
    assert "applied_cmd_ang" in m["fields"] and not any(k.startswith("odom_") for k in m["fields"])
    np.testing.assert_array_equal(f["applied_cmd_ang"][:, 2:], f["cmd_ang"][:, :-2])
    np.testing.assert_allclose(f["ang_vel"], f["applied_cmd_ang"], atol=1e-4)
    assert "Actuation latency: 2 control period(s)" in (tmp_path / "ds" / "README.md").read_text()


def test_card_declares_both_splits_for_hugging_face(tmp_path, small_gen):
    out = tmp_path / "ds"
    m = generate(small_gen(), out)["manifest"]
    text = (out / "README.md").read_text()
    front = yaml.safe_load(text.split("---")[1])
    files = {d["split"]: d["path"] for d in front["configs"][0]["data_files"]}
    assert files == {"train": "train/train-*.parquet", "eval": "eval/eval-*.parquet"}
    assert f"{m['coverage']['cv']:.3f}" in text
    for split, pattern in files.items():
        assert len(list(out.glob(pattern))) == m["splits"][split]["n_shards"]


def test_coverage_is_measured_and_recorded(tmp_path, small_gen):
    cfg = small_gen(n_shards=4, per_shard=500, env=EnvConfig(backend="kinematic"))
    cov = generate(cfg, tmp_path / "ds")["manifest"]["coverage"]
    assert cov["n_samples"] == 4 * 500 * 100
    assert sum(map(sum, cov["counts_xy"])) <= cov["n_samples"]
    assert 0.1 < cov["cv"] < 0.3 and cov["bins"] == 16
