"""Fault injection for slgcm: kills during checkpoint saves, full disks, bit flips, malformed files.

Each fault is produced for real where the machine allows it (a second filesystem under /dev/shm, a small tmpfs
mounted by root) and by a patched writer otherwise; each test then shows what the user gets: one line, the
documented exit status, and no file damaged or left behind (docs/faults.md).
"""

from __future__ import annotations

import contextlib
import csv
import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from slgcm.data.manifest import read_manifest
from slgcm.errors import DatasetError, StorageError
from slgcm.training.train import train

pytestmark = pytest.mark.faults
BIN = Path(sys.executable).parent
FAST = ["trainer.enable_progress_bar=false", "callbacks.activation_snapshots.every_n_steps=null"]
SHM = Path("/dev/shm")


@contextlib.contextmanager
def small_filesystem(path: Path, size: str):
    """Mount a tmpfs of ``size`` at ``path``; yield True, or False where mounting is not permitted."""
    path.mkdir(parents=True, exist_ok=True)
    try:
        ok = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                            capture_output=True).returncode == 0
    except OSError:
        ok = False
    try:
        yield ok
    finally:
        if ok:
            subprocess.run(["umount", "-l", str(path)], capture_output=True)


def other_filesystem(tmp_path: Path) -> Path:
    """A folder on another filesystem than $TMPDIR (/dev/shm), or skip."""
    if not SHM.is_dir() or os.stat(SHM).st_dev == os.stat(Path(os.environ.get("TMPDIR", "/tmp"))).st_dev:
        pytest.skip("no second filesystem beside $TMPDIR (/dev/shm)")
    d = SHM / f"slgcm-faults-{os.getpid()}-{tmp_path.name}"
    d.mkdir()
    return d


def _one_error_line(p: subprocess.CompletedProcess, prog: str) -> str:
    assert "Traceback" not in p.stderr, p.stderr[-3000:]
    lines = [x for x in p.stderr.splitlines() if x.startswith(f"{prog}: error:")]
    assert len(lines) == 1, p.stderr[-3000:]
    return lines[0]


def _temps(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob(".*") if ".tmp-" in p.name)


# --- a kill during a checkpoint save --------------------------------------------------------------------------

_SAVE = textwrap.dedent("""
    import os, signal, sys, torch
    from lightning.fabric.utilities.cloud_io import _atomic_save
    import slgcm.atomic
    from slgcm.training.checkpointing import AtomicCheckpointIO
    path, which, when = sys.argv[1], sys.argv[2], sys.argv[3]
    kill = lambda *a, **k: os.kill(os.getpid(), signal.SIGKILL)
    if when == "before_rename":
        slgcm.atomic.os.replace = kill
    elif when == "after_rename":
        slgcm.atomic.fsync_dir = kill
    ckpt = {"value": torch.full((12_000_000,), 2.0)}  # 48 MB: a copy across filesystems takes a while
    (_atomic_save if which == "lightning" else AtomicCheckpointIO().save_checkpoint)(ckpt, path)
""")


def _kill_when_written(script_args: list[str], last: Path, tmp_dir: Path) -> None:
    """Start a save over ``last`` and SIGKILL it the moment ``last`` (or a temporary beside it) changes."""
    before = last.stat()
    p = subprocess.Popen([sys.executable, "-c", _SAVE, *script_args], env=dict(os.environ, TMPDIR=str(tmp_dir)))
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and p.poll() is None:
            st = last.stat()
            if (st.st_mtime_ns, st.st_size, st.st_ino) != (before.st_mtime_ns, before.st_size, before.st_ino) or \
                    any(".tmp-" in q.name for q in last.parent.iterdir()):
                break
            time.sleep(0.0005)
        p.kill()
    finally:
        p.wait()


@pytest.mark.parametrize("which,when", [("lightning", "mid_write"), ("slgcm", "mid_write"),
                                        ("slgcm", "before_rename"), ("slgcm", "after_rename")])
def test_kill_during_a_checkpoint_save_on_another_filesystem(tmp_path, which, when):
    """Lightning's save wrote in $TMPDIR and copied the file over last.ckpt on another filesystem: killed during
    the copy, last.ckpt was truncated (the issue's 6 of 6). AtomicCheckpointIO writes beside last.ckpt and renames:
    killed as its temporary appears, or just before the rename, last.ckpt is still the previous checkpoint,
    whole; killed just after the rename, it is the new one, whole."""
    folder = other_filesystem(tmp_path)
    try:
        last = folder / "last.ckpt"
        torch.save({"value": torch.full((4,), 1.0)}, last)
        if when == "mid_write":
            _kill_when_written([str(last), which, when], last, tmp_path)
        else:
            subprocess.run([sys.executable, "-c", _SAVE, str(last), which, when], timeout=120,
                           env=dict(os.environ, TMPDIR=str(tmp_path)))
        try:
            value = torch.load(last, weights_only=True)["value"]
        except Exception:  # noqa: BLE001 - the damage being demonstrated
            value = None
        if which == "lightning":
            if value is not None and value.numel() == 12_000_000:
                pytest.skip("the copy finished before the kill landed; nothing shown this time")
            assert value is None  # the fault, reproduced: last.ckpt is neither the old nor the new checkpoint
        elif when == "after_rename":
            assert value is not None and value.numel() == 12_000_000 and float(value[-1]) == 2.0
        else:
            assert value is not None and value.tolist() == [1.0, 1.0, 1.0, 1.0]
            assert not [q for q in tmp_path.rglob("*") if q.is_file()]  # nothing in $TMPDIR
            stale = _temps(folder)
            from slgcm.training.checkpointing import AtomicCheckpointIO

            AtomicCheckpointIO().save_checkpoint({"value": torch.full((3,), 3.0)}, last)
            assert torch.load(last, weights_only=True)["value"].tolist() == [3.0, 3.0, 3.0]
            assert len(stale) <= 1 and not _temps(folder)  # the killed writer's temporary is swept by the next
    finally:
        subprocess.run(["rm", "-rf", str(folder)])


def _metrics(run: Path) -> list[dict]:
    with open(run / "csv" / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    keep = ("step", "train/loss", "val/loss", "val/pos_err_cm")
    # the rows of one step may come in either order (a resumed run logs a step's learning rate and losses again)
    return sorted(({k: r.get(k, "") for k in keep} for r in rows), key=lambda r: (int(r["step"]), *r.values()))


_TRAIN_KILLED = textwrap.dedent("""
    import os, signal, sys
    import slgcm.training.checkpointing as ck
    import slgcm.training.module as mod
    where, step = sys.argv[1].rsplit("_", 1)
    step = int(step)
    die = lambda: os.kill(os.getpid(), signal.SIGKILL)
    if where == "checkpoint":  # the moment last.ckpt of that step is on disk
        save = ck.AtomicCheckpointIO.save_checkpoint
        def killing_save(self, checkpoint, path, storage_options=None):
            save(self, checkpoint, path, storage_options)
            if os.path.basename(str(path)) == "last.ckpt" and checkpoint["global_step"] == step:
                die()
        ck.AtomicCheckpointIO.save_checkpoint = killing_save
    else:  # as that step's batch starts, between checkpoints
        start = mod.GridCellModule.on_train_batch_start
        def killing_start(self, batch, batch_idx):
            if self.trainer.global_step == step:
                die()
            return start(self, batch, batch_idx)
        mod.GridCellModule.on_train_batch_start = killing_start
    from slgcm.training.train import main
    sys.argv = ["slgcm-train", *sys.argv[2:]]
    main()
""")


@pytest.mark.parametrize("kill_at,resumes_at", [("checkpoint_10", 10), ("step_15", 10), ("checkpoint_20", 20)])
def test_killed_training_resumes_and_logs_every_row_once(compose_cfg, dataset_parquet, tmp_path, capsys, kill_at,
                                                          resumes_at):
    """SIGKILL at a checkpoint (step 10 of 20), between checkpoints (step 15), and at the final step's checkpoint
    (before the post-fit validation), the run folder on /dev/shm; then the same command again, and once more.
    The resumed run continues from the last checkpoint, and its metrics.csv has exactly the rows of an
    uninterrupted run: none lost, none doubled (before: the checkpoint batch's rows were lost, the learning-rate
    row at the checkpoint's step doubled, and after a kill at the final step every rerun added a validation row
    one step early). The third call has nothing to do and writes nothing."""
    folder = other_filesystem(tmp_path)
    try:
        common = ["experiment=smoke", f"data.root={dataset_parquet}", *FAST, "trainer.log_every_n_steps=1"]
        ref = tmp_path / "ref"
        train(compose_cfg(*common, f"paths.output_dir={ref}"))  # the uninterrupted run, in this process
        run = folder / "run"
        last = run / "checkpoints" / "last.ckpt"
        killed = subprocess.run([sys.executable, "-c", _TRAIN_KILLED, kill_at, *common, f"hydra.run.dir={run}"],
                                env=dict(os.environ, OMP_NUM_THREADS="1"), capture_output=True, timeout=300)
        assert killed.returncode == -signal.SIGKILL
        assert torch.load(last, weights_only=False)["global_step"] == resumes_at
        # the reruns in this process (what slgcm-train runs, without its 5 s of start-up)
        train(compose_cfg(*common, f"paths.output_dir={run}", f"ckpt_path={last}"))
        assert torch.load(last, weights_only=False)["global_step"] == 20
        assert _metrics(run) == _metrics(ref)
        assert not _temps(run)
        stamps = {f: f.stat().st_mtime_ns for f in run.rglob("*") if f.is_file() and ".hydra" not in f.parts}
        capsys.readouterr()
        train(compose_cfg(*common, f"paths.output_dir={run}", f"ckpt_path={last}"))
        err = capsys.readouterr().err
        assert "finished at step 20" in err and "nothing to do" in err
        assert {f: f.stat().st_mtime_ns for f in stamps} == stamps and _metrics(run) == _metrics(ref)
    finally:
        subprocess.run(["rm", "-rf", str(folder)])


_TRAIN_SIGTERMED = textwrap.dedent("""
    import os, signal, sys
    import slgcm.training.module as mod
    hook, step = sys.argv[1].rsplit(":", 1)
    step = int(step)
    def sigterm_then(hook_fn):
        def hooked(self, *args, **kwargs):
            if self.trainer.global_step == step:
                os.kill(os.getpid(), signal.SIGTERM)  # what a cluster sends, at a chosen moment
            return hook_fn(self, *args, **kwargs) if hook_fn else None
        return hooked
    setattr(mod.GridCellModule, hook, sigterm_then(getattr(mod.GridCellModule, hook, None)))
    from slgcm.training.train import main
    sys.argv = ["slgcm-train", *sys.argv[2:]]
    main()
""")


@pytest.mark.parametrize("when,stops_at", [("on_before_optimizer_step:46", 47), ("on_train_epoch_start:48", 49)],
                         ids=["mid_epoch", "epoch_start"])
def test_sigterm_stops_at_the_end_of_the_batch_and_saves_that_step(compose_cfg, dataset_parquet, tmp_path, when,
                                                                    stops_at):
    """A cluster's preemption: SIGTERM used to end the run at the end of its epoch (thousands of steps away on a
    large dataset) with status 0, as if finished. Now it stops after the current batch, saves last.ckpt at that
    step, says so in one line with status 143, and the resumed run logs what the uninterrupted run logs. Sent
    mid-step, and as an epoch starts (4 batches an epoch here): stopped before an epoch's first batch, Lightning's
    restore validated one step early from then on."""
    common = ["experiment=smoke", f"data.root={dataset_parquet}", *FAST, "trainer.log_every_n_steps=1",
              "trainer.max_steps=120", "trainer.val_check_interval=50",
              "callbacks.model_checkpoint.every_n_train_steps=5"]
    run = tmp_path / "run"
    last = run / "checkpoints" / "last.ckpt"
    p = subprocess.run([sys.executable, "-c", _TRAIN_SIGTERMED, when, *common, f"hydra.run.dir={run}"],
                       env=dict(os.environ, OMP_NUM_THREADS="1"), capture_output=True, text=True, timeout=300)
    assert p.returncode == 143, p.stderr[-2000:]
    lines = [x for x in p.stderr.splitlines() if x.startswith("slgcm-train: interrupted by SIGTERM at step ")]
    assert lines == [f"slgcm-train: interrupted by SIGTERM at step {stops_at}; resume with ckpt_path={last}"]
    assert torch.load(last, weights_only=False)["global_step"] == stops_at
    ref = tmp_path / "ref"
    train(compose_cfg(*common, f"paths.output_dir={ref}"))
    train(compose_cfg(*common, f"paths.output_dir={run}", f"ckpt_path={last}"))
    assert _metrics(run) == _metrics(ref)


def test_a_line_cut_by_a_kill_is_dropped_on_resume(tmp_path):
    """A kill during Lightning's append leaves a last line without its newline, its number cut mid-digit."""
    from slgcm.training.loggers import read_complete_rows

    path = tmp_path / "metrics.csv"
    path.write_text("epoch,step,train/loss\n0,0,2.5\n0,1,2.4\n0,2,2.")
    assert read_complete_rows(path) == (["epoch", "step", "train/loss"],
                                        [{"epoch": "0", "step": "0", "train/loss": "2.5"},
                                         {"epoch": "0", "step": "1", "train/loss": "2.4"}])
    path.write_text("epoch,step,train/loss\n0,0,2.5\n0,1\n")  # a short row
    assert [r["step"] for r in read_complete_rows(path)[1]] == ["0"]


def test_stale_temporaries_of_dead_writers_on_this_host_are_swept(tmp_path):
    """A SIGKILLed writer leaves its temporary; the next writer of that name removes it, but not one of a live
    process, nor one written by another host sharing the folder (its PIDs mean nothing here)."""
    from slgcm.atomic import sweep_stale_temps, temp_name

    mine = temp_name(tmp_path / "last.ckpt").name
    tag = mine.rsplit("-", 1)[1]
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    names = {f".last.ckpt.tmp-{dead}-{tag}": "dead", f".last.ckpt.tmp-{dead}-{tag}.parts": "dead",
             f".last.ckpt.tmp-{os.getppid()}-{tag}": "alive", f".last.ckpt.tmp-{dead}-00000000": "other host",
             f".other.ckpt.tmp-{dead}-{tag}": "another file", "last.ckpt": "the checkpoint"}
    for name in names:
        (tmp_path / name).mkdir() if name.endswith(".parts") else (tmp_path / name).write_text(names[name])
    removed = sweep_stale_temps(tmp_path / "last.ckpt")
    assert sorted(p.name for p in removed) == sorted(n for n, why in names.items() if why == "dead")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(n for n, why in names.items() if why != "dead")


# --- full disks -------------------------------------------------------------------------------------------------

def test_a_full_disk_during_training_keeps_every_finished_checkpoint(compose_cfg, dataset_parquet, tmp_path,
                                                                     monkeypatch):
    """Checkpoints of 85 kB every 2 steps on a 512 kB filesystem: the disk fills mid-run. Before, a raw traceback
    and a half-written step_*.ckpt under its final name; now one StorageError naming the filesystem, every
    step_*.ckpt and last.ckpt whole, no temporary left. Without permission to mount, torch.save is made to fail
    as a full disk does."""
    overrides = ["experiment=smoke", f"data.root={dataset_parquet}", *FAST, "trainer.val_check_interval=2",
                 "trainer.max_steps=40", "trainer.limit_val_batches=0", "validate_after_fit=false"]
    with small_filesystem(tmp_path / "disk", "512k") as mounted:
        run = tmp_path / "disk" / "run"
        if not mounted:
            import slgcm.training.checkpointing

            calls = {"n": 0}
            real = torch.save

            def failing_save(obj, f, *a, **kw):
                calls["n"] += 1
                if calls["n"] > 5:
                    f.write(b"\0" * 1000)
                    raise OSError(errno.ENOSPC, "No space left on device")
                return real(obj, f, *a, **kw)

            monkeypatch.setattr(slgcm.training.checkpointing.torch, "save", failing_save)
        cfg = compose_cfg(*overrides, f"paths.output_dir={run}", "trainer.val_check_interval=2",
                          "callbacks.model_checkpoint.every_n_train_steps=2")
        with pytest.raises(StorageError, match=r"no space left on the filesystem at .*MB free"):
            train(cfg)
        ckpts = sorted((run / "checkpoints").glob("*.ckpt"))
        assert len(ckpts) >= 2
        for c in ckpts:
            assert torch.load(c, weights_only=False)["global_step"] > 0  # whole, not truncated
        assert not _temps(run)


def test_slgcm_train_on_a_full_disk_is_one_line_and_status_1(dataset_parquet, tmp_path):
    with small_filesystem(tmp_path / "disk", "256k") as mounted:
        if not mounted:
            pytest.skip("mounting a tmpfs is not permitted here (the in-process test patches the writer)")
        run = tmp_path / "disk" / "run"
        p = subprocess.run([str(BIN / "slgcm-train"), "experiment=smoke", f"data.root={dataset_parquet}", *FAST,
                            "trainer.max_steps=40", "trainer.val_check_interval=2", "trainer.limit_val_batches=0",
                            f"hydra.run.dir={run}"], capture_output=True, text=True, timeout=300,
                           env=dict(os.environ, OMP_NUM_THREADS="1"))
        assert p.returncode == 1
        line = _one_error_line(p, "slgcm-train")
        assert "no space left on the filesystem at " in line and str(tmp_path / "disk") in line
        assert not _temps(run)


_EXPORT_UNCHECKED = textwrap.dedent("""
    import sys
    import slgcm.outputs.writers
    slgcm.outputs.writers.check_free_space = lambda *a, **k: None  # as if the disk filled up after the check
    from slgcm.outputs.cli import export_main
    sys.argv = ["slgcm-export", *sys.argv[1:]]
    export_main()
""")


def test_hdf5_export_on_a_full_disk_is_one_line_not_a_crash(trained, dataset_parquet, tmp_path):
    """h5py crashed the process (exit 139) when the disk filled under it. The free-space check refuses first; with
    that check bypassed (the disk filled after it), the reservation of the file's blocks refuses, still before
    HDF5 writes anything."""
    with small_filesystem(tmp_path / "disk", "64k") as mounted:
        if not mounted:
            pytest.skip("mounting a tmpfs is not permitted here")
        out = tmp_path / "disk" / "acts.h5"
        args = [str(trained), "--data", str(dataset_parquet), "--out", str(out)]
        p = subprocess.run([str(BIN / "slgcm-export"), *args], capture_output=True, text=True, timeout=300)
        assert p.returncode == 1
        assert "MB free to write" in _one_error_line(p, "slgcm-export") and not list(out.parent.iterdir())
        p = subprocess.run([sys.executable, "-c", _EXPORT_UNCHECKED, *args], capture_output=True, text=True,
                           timeout=300)
        assert p.returncode == 1, (p.returncode, p.stderr[-2000:])  # not -11 / 139
        assert "no space left on the filesystem at" in _one_error_line(p, "slgcm-export")
        assert str(out.parent) in _one_error_line(p, "slgcm-export")
        assert not list(out.parent.iterdir())


@pytest.mark.parametrize("suffix", [".npz", ".parquet"])
def test_export_on_a_full_disk_leaves_the_earlier_file_whole(trained, dataset_parquet, tmp_path, suffix):
    from slgcm.outputs.export import export_activations

    with small_filesystem(tmp_path / "disk", "96k") as mounted:
        if not mounted:
            pytest.skip("mounting a tmpfs is not permitted here")
        out = tmp_path / "disk" / f"acts{suffix}"
        out.write_bytes(b"earlier export")
        with pytest.raises(StorageError, match="filesystem at"):
            export_activations(trained, dataset_parquet, out, max_trajectories=16)
        assert out.read_bytes() == b"earlier export" and sorted(out.parent.iterdir()) == [out]


# --- bit flips and damaged values -------------------------------------------------------------------------------

def test_a_bit_flip_in_a_shard_stops_training_naming_the_shard(compose_cfg, make_dataset):
    """A flipped bit used to train silently (data.verify was off by default)."""
    root = make_dataset("flipped")
    shard = read_manifest(root).split_shards("train")[1].path
    data = bytearray(shard.read_bytes())
    data[len(data) // 2] ^= 0x04
    shard.write_bytes(bytes(data))
    with pytest.raises(DatasetError, match=r"for shard train/train-00001-of-00002\.parquet, got .*trajgen validate"):
        train(compose_cfg("experiment=smoke", f"data.root={root}", *FAST))


def test_positions_far_outside_the_arena_are_refused_even_unverified(compose_cfg, make_dataset):
    """A shard rewritten with positions of 1.5e12 m (a valid file, checksum off) trained and exited 0."""
    import pyarrow.parquet as pq

    root = make_dataset("wild")
    shard = read_manifest(root).split_shards("train")[0].path
    table = pq.read_table(shard)
    pos = np.array(table.column("target_pos").combine_chunks().flatten().flatten().to_numpy()).reshape(-1, 20, 2)
    pos[3, 7] = [1.5e12, 0.0]
    import pyarrow as pa

    col = pa.FixedSizeListArray.from_arrays(pa.FixedSizeListArray.from_arrays(pa.array(pos.reshape(-1)), 2), 20)
    pq.write_table(table.set_column(table.schema.get_field_index("target_pos"), "target_pos", col), shard)
    with pytest.raises(DatasetError, match=r"expected 'target_pos' inside the arena .* 1 positions outside it "
                                           r"\(up to \|1\.5e\+12\| m\)"):
        train(compose_cfg("experiment=smoke", f"data.root={root}", *FAST, "data.verify=false"))


def test_non_finite_values_are_refused(make_dataset):
    import pyarrow as pa
    import pyarrow.parquet as pq

    from slgcm.data.shards import read_shard

    root = make_dataset("nan")
    m = read_manifest(root)
    shard = m.split_shards("eval")[0]
    table = pq.read_table(shard.path)
    vel = np.array(table.column("ego_vel").combine_chunks().flatten().flatten().to_numpy()).reshape(-1)
    vel[[5, 9]] = [np.nan, np.inf]
    col = pa.FixedSizeListArray.from_arrays(pa.FixedSizeListArray.from_arrays(pa.array(vel), 3), 20)
    pq.write_table(table.set_column(table.schema.get_field_index("ego_vel"), "ego_vel", col), shard.path)
    with pytest.raises(DatasetError, match=r"expected finite values in 'ego_vel' of shard eval/.*, got 2 NaN"):
        read_shard(m, shard, ("ego_vel", "target_pos"), verify=False)


# --- malformed files ---------------------------------------------------------------------------------------------

MANIFEST_DAMAGE = {
    "not_an_object": lambda m: [m],
    "shards_not_a_list": lambda m: {**m, "shards": 5},
    "T_a_string": lambda m: {**m, "T": "x"},
    "T_fractional": lambda m: {**m, "T": 2.5},
    "dt_negative": lambda m: {**m, "dt": -0.1},
    "arena_null": lambda m: {**m, "arena": None},
    "arena_reversed": lambda m: {**m, "arena": {"xmin": 1, "xmax": -1, "ymin": -1, "ymax": 1}},
    "shard_not_an_object": lambda m: {**m, "shards": [3]},
    "shard_without_path": lambda m: {**m, "shards": [{k: v for k, v in m["shards"][0].items() if k != "path"}]},
    "sha_a_number": lambda m: {**m, "shards": [{**m["shards"][0], "sha256": 12}]},
    "count_a_string": lambda m: {**m, "shards": [{**m["shards"][0], "n_trajectories": "16"}]},
    "fields_a_list": lambda m: {**m, "fields": ["ego_vel"]},
    "field_shape_null": lambda m: {**m, "fields": {"ego_vel": {"dtype": "float32", "shape": None}}},
    "schema_true": lambda m: {**m, "schema_version": True},
}


@pytest.mark.parametrize("damage", sorted(MANIFEST_DAMAGE))
def test_a_malformed_manifest_is_a_dataset_error(make_dataset, damage):
    """Wrong types in manifest.json gave TypeError and KeyError tracebacks; each is now a DatasetError."""
    root = make_dataset("bad")
    path = root / "manifest.json"
    path.write_text(json.dumps(MANIFEST_DAMAGE[damage](json.loads(path.read_text()))))
    with pytest.raises(DatasetError, match=r"expected .* in .*manifest\.json"):
        read_manifest(root)


def test_a_binary_manifest_is_one_line_and_status_2_in_every_tool(trained, make_dataset, tmp_path):
    """A binary manifest.json was a UnicodeDecodeError traceback in slgcm-export and slgcm-eval (the wrong types
    above reach the tools through the same DatasetError)."""
    root = make_dataset("bad")
    path = root / "manifest.json"
    path.write_bytes(bytes(range(256)) * 4)
    for prog, args in (("slgcm-export", [str(trained), "--data", str(root), "--out", str(tmp_path / "a.h5")]),
                       ("slgcm-eval", [str(trained), "--data", str(root), "--out", str(tmp_path / "ev")])):
        p = subprocess.run([str(BIN / prog), *args], capture_output=True, text=True, timeout=300)
        assert p.returncode == 2, p.stderr[-2000:]
        assert str(path) in _one_error_line(p, prog)
    assert not list(tmp_path.glob("a.h5")) and not (tmp_path / "ev" / "decoding_error.csv").exists()


@pytest.mark.parametrize("damage", ["truncated", "zeros", "text"])
def test_a_damaged_checkpoint_is_a_checkpoint_error(trained, tmp_path, damage):
    from slgcm.errors import CheckpointError
    from slgcm.training.build import load_checkpoint

    bad = tmp_path / "bad.ckpt"
    data = trained.read_bytes()
    bad.write_bytes({"truncated": data[: len(data) // 2], "zeros": bytes(len(data)), "text": b"hello"}[damage])
    with pytest.raises(CheckpointError, match="expected a torch checkpoint"):
        load_checkpoint(bad)


def test_a_truncated_checkpoint_is_one_line_and_status_2(trained, dataset_parquet, tmp_path):
    bad = tmp_path / "bad.ckpt"
    bad.write_bytes(trained.read_bytes()[:1000])
    p = subprocess.run([str(BIN / "slgcm-eval"), str(bad), "--data", str(dataset_parquet), "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and "expected a torch checkpoint" in _one_error_line(p, "slgcm-eval")


def test_a_checkpoint_with_a_damaged_config_is_a_checkpoint_error(trained, tmp_path):
    from slgcm.errors import CheckpointError
    from slgcm.training.build import load_checkpoint

    ckpt = torch.load(trained, weights_only=False)
    ckpt["slgcm"]["config"]["model"]["net"]["hidden_size"] = "many"
    torch.save(ckpt, tmp_path / "x.ckpt")
    with pytest.raises(CheckpointError, match="whose network cannot be rebuilt"):
        load_checkpoint(tmp_path / "x.ckpt")


# --- signals ------------------------------------------------------------------------------------------------------

def test_sigterm_during_an_export_leaves_no_temporary(trained, make_dataset, tmp_path):
    """SIGTERM used to kill the export with its .tmp-PID files beside the output."""
    root = make_dataset("big", per_shard=400, n_eval_shards=3)
    out = tmp_path / "out" / "acts.npz"
    out.parent.mkdir()
    p = subprocess.Popen([str(BIN / "slgcm-export"), str(trained), "--data", str(root), "--out", str(out),
                          "--batch-size", "8"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not _temps(out.parent):
        time.sleep(0.01)
    assert _temps(out.parent), "the export never started writing"
    p.send_signal(signal.SIGTERM)
    err = p.communicate(timeout=60)[1]
    assert p.returncode == 128 + signal.SIGTERM and "interrupted by SIGTERM" in err and "Traceback" not in err
    assert not list(out.parent.iterdir())
