"""Faults of the ``gridstats`` command: malformed inputs, invalid options, full disks, interrupts.

Every malformed file or invalid value must give exit status 2 and one line on stderr; every failed write
exit status 1, one line naming the path and the free space, no temporary file left and no earlier output
damaged. The disk is a small tmpfs where this runs as root (mounting works), else the writer's file object
is swapped for one that raises ENOSPC past a byte budget.
"""

from __future__ import annotations

import contextlib
import errno
import importlib.util
import json
import os
import random
import shutil
import signal
import subprocess
import time
from pathlib import Path

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

import gridstats._atomic as atomic
import gridstats.cli as gridstats_cli
from gridstats.cli import app

pytestmark = pytest.mark.faults

T, U = 1500, 3


def _fixture_writers():
    """The HDF5 and Parquet writers of gridstats' own I/O tests, so the fuzz damages the files they make."""
    path = Path(__file__).parents[1] / "gridstats" / "test_io_cli.py"
    spec = importlib.util.spec_from_file_location("_gridstats_test_io_cli", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.write_h5, mod.write_parquet_nested


@pytest.fixture(scope="module")
def arrays():
    rng = np.random.default_rng(7)
    pos = rng.uniform(-1, 1, (T, 2)).astype(np.float32)
    x = np.linspace(0, 6 * np.pi, T)
    act = np.stack([np.cos(3 * pos[:, 0]) + np.cos(3 * pos[:, 1]), rng.uniform(0, 1, T), np.sin(x)], axis=1)
    return {
        "activations": act.astype(np.float32).reshape(3, T // 3, U),
        "positions": pos.reshape(3, T // 3, 2),
        "headings": rng.uniform(0, 2 * np.pi, T).astype(np.float32).reshape(3, T // 3),
        "extent": np.array([[-1.0, 1.0], [-1.0, 1.0]]),
        "config": json.dumps({"seed": 7}),
    }


@pytest.fixture(scope="module")
def files(tmp_path_factory, arrays):
    """One well-formed file of each format, written the way the I/O tests write them."""
    d = tmp_path_factory.mktemp("inputs")
    write_h5, write_parquet = _fixture_writers()
    np.savez(d / "a.npz", **arrays)
    np.savez_compressed(d / "c.npz", **arrays)
    write_h5(d / "a.h5", arrays)
    write_parquet(d / "a.parquet", arrays)
    np.savez(d / "nohd.npz", **{k: v for k, v in arrays.items() if k != "headings"})  # one figure less to draw
    np.save(d / "b.npy", arrays["activations"])
    np.save(d / "b.positions.npy", arrays["positions"])
    return d


def _run(args):
    r = CliRunner().invoke(app, [str(a) for a in args])
    return r.exit_code, r.stdout, r.stderr.splitlines()


@contextlib.contextmanager
def _no_hang(seconds):
    """Fail the whole run, with the stack, if a C library loops forever (pytest alone would stall)."""
    import faulthandler

    faulthandler.dump_traceback_later(seconds, exit=True)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()


def _assert_one_error(code, err, want_code, *fragments):
    assert code == want_code, (code, err)
    assert len(err) == 1 and err[0].startswith("gridstats: error: "), err
    assert "Traceback" not in err[0] and "internal" not in err[0], err
    for f in fragments:
        assert f in err[0], (f, err[0])


# ---------------------------------------------------------------------------------------------- malformed files


def _malformed(d, a):
    """name -> (command line after 'score', words of the one error line)."""
    act, pos = a["activations"], a["positions"]
    (d / "folder.npz").mkdir()
    (d / "empty.h5").write_bytes(b"")
    (d / "noise.h5").write_bytes(bytes(random.Random(0).randrange(256) for _ in range(4096)))
    (d / "noise.parquet").write_bytes(b"PAR1" + bytes(3000))
    os.mkfifo(d / "pipe.npz")
    np.savez(d / "strings.npz", activations=act.astype(str), positions=pos)
    np.savez(d / "complex.npz", activations=act, positions=pos, headings=a["headings"] + 1j)
    np.savez(d / "text_headings.npz", activations=act, positions=pos, headings=a["headings"].astype(str))
    np.save(d / "obj.npy", act)
    # np.savez would pickle an object array; allow_pickle must stay off when reading it back
    np.savez(d / "pickled.npz", activations=np.array([[object()] * U] * 4, dtype=object), positions=pos[0, :4])
    np.savez(d / "flat.npz", activations=act.reshape(-1), positions=pos)
    np.savez(d / "short.npz", activations=act, positions=pos[:, :10])
    np.savez(d / "nan_pos.npz", activations=act, positions=np.full_like(pos, np.nan))
    np.savez(d / "inf_pos.npz", activations=act, positions=np.full_like(pos, np.inf))
    np.savez(d / "bad_config.npz", activations=act, positions=pos, config="{'seed': 7}")
    np.savez(d / "extent3.npz", activations=act, positions=pos, extent=np.array([0.0, 1.0, 2.0]))
    np.savez(d / "reversed.npz", activations=act, positions=pos, extent=np.array([[1.0, -1.0], [-1.0, 1.0]]))
    np.save(d / "sib.npy", act)
    (d / "sib.positions.npy").mkdir()
    with h5py.File(d / "group.h5", "w") as f:
        f["activations"] = act
        f.create_group("config")
        f["positions"] = pos
    np.save(d / "obj.positions.npy", np.array([[None, None]] * 10, dtype=object), allow_pickle=True)
    return {
        "folder.npz": ("a directory at", "expected an activations file"),
        "empty.h5": ("empty file (0 bytes)",),
        "noise.h5": ("could not read it as .h5", "expected an HDF5 file"),
        "noise.parquet": ("could not read it as .parquet",),
        "pipe.npz": ("a named pipe at",),
        "strings.npz": ("expected 'activations' to hold real numbers, got dtype <U",),
        "complex.npz": ("expected 'headings' to hold real numbers, got dtype complex",),
        "text_headings.npz": ("expected 'headings' to hold real numbers, got dtype <U",),
        "pickled.npz": ("pickled Python object array", "member activations.npy"),
        "flat.npz": ("expected 'activations' of shape (T, U) or (N, steps, U), got (4500,)",),
        "short.npz": ("expected 'positions' of shape (3, 500, 2)", "got (3, 10, 2)"),
        "nan_pos.npz": ("expected finite 'positions', got all 3000 values NaN or infinite",),
        "inf_pos.npz": ("expected finite 'positions'",),
        "bad_config.npz": ("expected 'config' to be a JSON object in a string, got \"{'seed': 7}\"",),
        "extent3.npz": ("'extent'", "min < max, got [0.0, 1.0, 2.0]"),
        "reversed.npz": ("'extent'", "got [[1.0, -1.0], [-1.0, 1.0]]"),
        "sib.npy": ("sib.npy as an .npy array, got a directory at", "sib.positions.npy"),
        "group.h5": ("expected 'config' to be a dataset, got a Group",),
        "obj.npy": ("obj.positions.npy: expected a plain numeric or string array, got a pickled",),
    }


def test_every_malformed_file_is_one_line_and_exit_2(tmp_path, arrays):
    cases = _malformed(tmp_path, arrays)
    np.savez(tmp_path / "ok.npz", **arrays)
    for name, fragments in cases.items():
        blamed = str(tmp_path / Path(name).stem)  # the file, or its .positions.npy sibling
        code, out, err = _run(["score", tmp_path / name, "--out", tmp_path / "s.parquet"])
        _assert_one_error(code, err, 2, blamed, *fragments)
        assert out == "" and not (tmp_path / "s.parquet").exists(), name
        if name in ("extent3.npz", "reversed.npz"):
            continue  # a null is binned over the scored file's extent, which overrides its own
        # as a null file it is refused the same way, and blamed by name
        code, out, err = _run(["score", tmp_path / "ok.npz", "--out", tmp_path / "s.parquet", "--null", tmp_path / name])
        _assert_one_error(code, err, 2, blamed, *fragments)
        assert not (tmp_path / "s.parquet").exists(), name


def test_a_damaged_hdf5_heap_is_refused_not_looped_on(tmp_path, files):
    """One flipped bit in the config string's global heap sent HDF5 2.0 into an endless loop."""
    data = bytearray((files / "a.h5").read_bytes())
    heap = data.index(b"GCOL\x01\x00\x00\x00")
    # the first object's size (8 bytes at +24, after the 16-byte collection and 8-byte object headers)
    size_at = heap + 16 + 8
    assert int.from_bytes(data[size_at : size_at + 8], "little") == len(json.dumps({"seed": 7}))
    data[size_at] ^= 0x10  # 11 -> 27 bytes: the walk then lands in zeroed free space, an object of size 0
    (tmp_path / "heap.h5").write_bytes(data)
    with _no_hang(60):
        code, _, err = _run(["score", tmp_path / "heap.h5", "--out", tmp_path / "s.parquet"])
    _assert_one_error(code, err, 2, "global heap", "damaged")


def test_fuzz_truncated_and_flipped_files(tmp_path, files):
    """Seeded cuts and bit flips of real files: exit 2 with one line, or 0 with a sane table; never a crash."""
    rnd = random.Random(20260)
    seen = {0: 0, 2: 0}
    with _no_hang(120):
        for name in ("a.npz", "c.npz", "a.h5", "a.parquet", "b.npy"):
            data = (files / name).read_bytes()
            n = len(data)
            damaged = [data[:cut] for cut in (1, 7, rnd.randrange(8, 600), rnd.randrange(n // 2, n), n - 1)]
            for _ in range(4):
                b = bytearray(data)
                # headers and footers hold the structure; the middle is mostly numbers
                at = rnd.randrange(600) if rnd.random() < 0.5 else rnd.randrange(max(0, n - 600), n)
                b[at] ^= 1 << rnd.randrange(8)
                damaged.append(bytes(b))
            for i, blob in enumerate(damaged):
                case = tmp_path / f"{i}_{name}"
                case.mkdir()
                (case / name).write_bytes(blob)
                if name == "b.npy":
                    shutil.copy(files / "b.positions.npy", case)
                out = case / "s.parquet"
                code, stdout, err = _run(["score", case / name, "--out", out])
                assert code in (0, 2), (case, code, err)
                seen[code] += 1
                assert not any("Traceback" in ln or "internal" in ln for ln in err), err
                if code == 2:
                    _assert_one_error(code, err, 2, str(case / name))
                    assert not out.exists()
                else:  # harmless damage (a flipped number): a whole table, every line of stderr a warning
                    assert pq.read_table(out).num_rows == U and f"wrote {out}" in stdout
                    assert all(ln.startswith("gridstats: warning: ") for ln in err), err
    assert seen[2] >= 25  # every cut is an error; most header flips are too


# ---------------------------------------------------------------------------------------------- invalid options


def test_invalid_option_values_exit_2_and_say_what_is_there(tmp_path, files):
    ok = files / "a.npz"
    (tmp_path / "a_file").write_text("x")
    (tmp_path / "dir.parquet").mkdir()
    (tmp_path / "fig.png").write_bytes(b"GIF89a not a png")
    cases = [
        (["score", ok, "--out", tmp_path / "s.txt"], "expected --out ending in .parquet or .csv"),
        (["score", ok, "--out", tmp_path / "dir.parquet"], "expected --out to name a table file, got a directory at"),
        (["score", ok, "--out", tmp_path / "a_file" / "s.parquet"], "got a file at " + str(tmp_path / "a_file")),
        (["score", ok, "--out", tmp_path / "nodir" / "s.parquet"], "got none at"),
        (["score", ok, "--out", tmp_path / "s.parquet", "--extent", "1,0,0,1"], "min < max"),
        (["score", ok, "--out", tmp_path / "s.parquet", "--extent", "0,1,nan,1"], "min < max"),
        (["score", ok, "--out", tmp_path / "s.parquet", "--extent", "0,1"], "XMIN,XMAX,YMIN,YMAX"),
        (["score", ok, "--out", tmp_path / "s.parquet", "--nan-mode", "skip"], "expected --nan-mode 'exclude' or"),
        (["score", ok, "--out", tmp_path / "s.parquet", "--sigma", "inf"], "expected --sigma to be a finite"),
        (["score", ok, "--out", tmp_path / "s.parquet", "--null", tmp_path], "got a directory at"),
        (["plot", ok, "--out", tmp_path / "a_file"], "expected --out to be a directory, got a file at"),
        (["report", ok, "--out", tmp_path / "a_file" / "r"], "got a file at " + str(tmp_path / "a_file")),
        (["report", ok, "--out", tmp_path / "r", "--figure", tmp_path], "got a directory at"),
        (["report", ok, "--out", tmp_path / "r", "--figure", tmp_path / "fig.png"], "expected --figure to name a PNG"),
        (["score", tmp_path / "a_file", "--out", tmp_path / "s.parquet"], "expected a file ending in"),
        (["score", tmp_path, "--out", tmp_path / "s.parquet"], "expected an activations file, got a directory at"),
    ]
    for args, fragment in cases:
        code, out, err = _run(args)
        _assert_one_error(code, err, 2, fragment)
        assert out == "", args
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "dir.parquet", "fig.png"]  # nothing written
    # typer's own range checks: usage errors, also 2
    for opt, value in (("--seed", "-1"), ("--shuffles", "1000000"), ("--bins", "1"), ("--sigma", "-1")):
        code, _, _ = _run(["score", ok, "--out", tmp_path / "s.parquet", opt, value])
        assert code == 2, opt


def test_help_states_the_exit_status():
    for args in (["--help"], ["score", "--help"], ["plot", "--help"], ["report", "--help"]):
        r = CliRunner().invoke(app, args, terminal_width=200)
        text = " ".join(r.stdout.split())
        assert "Exit status: 0 ok; 1 runtime failure (disk full, unwritable folder" in text, args
        assert "2 invalid input (a bad option value, or a missing, damaged or malformed file)" in text, args


# ---------------------------------------------------------------------------------------------- full disks


@contextlib.contextmanager
def _small_disk(path: Path, size: str):
    """A tmpfs of ``size`` at ``path`` when mounting is allowed (root), else a plain folder: yields the mode."""
    path.mkdir()
    allowed = not os.environ.get("GRIDSTATS_FAULTS_NO_MOUNT")  # set it to test the fallback where mounting works
    if allowed and getattr(os, "geteuid", lambda: 1)() == 0 and shutil.which("mount"):
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
        if r.returncode == 0:
            try:
                yield "tmpfs"
            finally:
                if subprocess.run(["umount", str(path)], capture_output=True).returncode != 0:
                    subprocess.run(["umount", "-l", str(path)], capture_output=True)
            return
    yield "patched"


def _fill(disk: Path, leave: int, mode: str, monkeypatch) -> None:
    """Leave about ``leave`` bytes for any one file: a filler on the tmpfs, or a byte budget on each write."""
    if mode == "tmpfs":
        free = shutil.disk_usage(disk).free
        with open(disk / "filler", "wb") as f, contextlib.suppress(OSError):
            f.write(b"\0" * max(0, free - leave))
        return
    real = atomic._fdopen

    class Capped:
        def __init__(self, fd, mode):
            self._f, self._left = real(fd, mode), leave

        def write(self, b):
            self._left -= len(b)
            if self._left < 0:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return self._f.write(b)

        def __getattr__(self, name):
            return getattr(self._f, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._f.close()

    monkeypatch.setattr(atomic, "_fdopen", Capped)


def _unfill(disk, monkeypatch):
    (disk / "filler").unlink(missing_ok=True)
    monkeypatch.setattr(atomic, "_fdopen", os.fdopen)


def _complete(path: Path) -> bool:
    """Whether a file gridstats wrote is whole (its format's end marker, or readable)."""
    data = path.read_bytes()
    if path.suffix == ".png":
        return data.startswith(b"\x89PNG") and data.endswith(b"IEND\xaeB`\x82")
    if path.suffix == ".pdf":
        return data.startswith(b"%PDF") and data.rstrip().endswith(b"%%EOF")
    if path.suffix == ".parquet":
        return pq.read_table(path).num_rows == U
    if path.suffix == ".html":
        return data.rstrip().endswith(b"</html>")
    if path.suffix == ".json":
        return isinstance(json.loads(data), dict)
    return data.endswith(b"\n")


def _snapshot(d: Path):
    return {p.name: p.read_bytes() for p in d.iterdir() if p.name != "filler"}


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_full_disk_on_the_score_table(tmp_path, files, monkeypatch, suffix):
    disk = tmp_path / "disk"
    with _small_disk(disk, "300k") as mode:
        out = disk / f"s{suffix}"
        code, _, err = _run(["score", files / "a.npz", "--out", out])
        assert code == 0, err
        before = out.read_bytes()
        _fill(disk, 1024, mode, monkeypatch)
        code, out_text, err = _run(["score", files / "c.npz", "--out", out, "--bins", "20"])
        _assert_one_error(code, err, 1, f"could not write {out}", "full disk", "free in", "free some space")
        assert out.read_bytes() == before and out_text == ""  # the earlier table is whole and unchanged
        assert sorted(p.name for p in disk.iterdir() if p.name != "filler") == [out.name]  # no temporary file
        _unfill(disk, monkeypatch)
        code, _, err = _run(["score", files / "c.npz", "--out", out, "--bins", "20"])
        assert code == 0 and out.read_bytes() != before, err


def test_full_disk_in_every_writer_of_report(tmp_path, files, monkeypatch):
    """Fill the disk to fail at the table, at a figure and at the page: each time exit 1 and nothing half-written."""
    disk = tmp_path / "disk"
    with _small_disk(disk, "1m") as mode:
        rep = disk / "rep"
        args = ["report", files / "nohd.npz", "--out", rep, "--top", "1", "--bins", "16"]
        code, _, err = _run(args)
        assert code == 0, err
        first = _snapshot(rep)
        failed_at = set()
        for leave in (4_000, 20_000, 48_000):
            _fill(disk, leave, mode, monkeypatch)
            code, _, err = _run(args)
            _assert_one_error(code, err, 1, f"could not write {rep}/", "full disk", "free")
            failed = Path(err[0].split("could not write ", 1)[1].split(":", 1)[0])
            failed_at.add(failed.suffix)
            now = _snapshot(rep)
            assert set(now) == set(first), sorted(set(now) ^ set(first))  # no temporary file, nothing missing
            assert now[failed.name] == first[failed.name]  # the one that failed is the earlier one, untouched
            assert all(_complete(rep / name) for name in now)  # the others: earlier or new, but whole
            _unfill(disk, monkeypatch)
        assert {".parquet", ".html"} <= failed_at and failed_at & {".png", ".pdf"}, failed_at


def test_full_disk_on_the_figures_of_plot(tmp_path, files, monkeypatch):
    disk = tmp_path / "disk"
    with _small_disk(disk, "300k") as mode:
        _fill(disk, 2_000, mode, monkeypatch)
        code, _, err = _run(["plot", files / "a.npz", "--out", disk / "figs", "--top", "1", "--bins", "16"])
        _assert_one_error(code, err, 1, f"could not write {disk / 'figs'}/grid_ratemaps.png", "full disk")
        assert list((disk / "figs").iterdir()) == []


def test_unwritable_folder_is_a_runtime_failure(tmp_path, files, monkeypatch):
    disk = tmp_path / "disk"
    with _small_disk(disk, "300k") as mode:
        out = disk / "s.parquet"
        if mode == "tmpfs":
            assert subprocess.run(["mount", "-o", "remount,ro", str(disk)]).returncode == 0
        elif os.geteuid() != 0:
            disk.chmod(0o500)
        else:  # root without mount: no real way to be refused, so refuse at the write
            def refuse(fd, mode):
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))

            monkeypatch.setattr(atomic, "_fdopen", refuse)
        try:
            code, _, err = _run(["score", files / "a.npz", "--out", out])
        finally:
            if mode != "tmpfs":
                disk.chmod(0o700)
        _assert_one_error(code, err, 1, f"could not write {out}", "expected a writable folder")
        assert list(disk.iterdir()) == []


def _cut_short_by(interrupt):
    """A stand-in for the writer's file whose first write stores half its bytes, then calls ``interrupt()``."""
    real = atomic._fdopen

    class CutShort:
        def __init__(self, fd, mode):
            self._f = real(fd, mode)

        def write(self, b):
            self._f.write(b[: len(b) // 2])
            interrupt()
            self._f.write(b[len(b) // 2:])  # not reached

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._f.close()

    return CutShort


def _ctrl_c():
    raise KeyboardInterrupt


def _sigterm():
    os.kill(os.getpid(), signal.SIGTERM)  # the handler main() installs raises here
    time.sleep(5)  # not reached


def test_interrupt_mid_write_exits_130_and_leaves_no_temporary_file(tmp_path, files, monkeypatch):
    out = tmp_path / "s.parquet"
    assert _run(["score", files / "a.npz", "--out", out])[0] == 0
    before = out.read_bytes()
    monkeypatch.setattr(atomic, "_fdopen", _cut_short_by(_ctrl_c))
    code, _, err = _run(["score", files / "c.npz", "--out", out, "--bins", "12"])
    _assert_one_error(code, err, 130, "interrupted")
    assert out.read_bytes() == before and [p.name for p in tmp_path.iterdir()] == ["s.parquet"]


def test_sigterm_mid_write_exits_143_and_leaves_no_temporary_file(tmp_path, files, monkeypatch):
    """SIGTERM used to end the process where it stood, its temporary file left beside the output."""
    out = tmp_path / "s.parquet"
    monkeypatch.setattr(atomic, "_fdopen", _cut_short_by(_sigterm))
    previous = signal.signal(signal.SIGTERM, gridstats_cli._on_sigterm)  # what main() installs
    try:
        code, _, err = _run(["score", files / "c.npz", "--out", out, "--bins", "12"])
    finally:
        signal.signal(signal.SIGTERM, previous)
    _assert_one_error(code, err, 143, "interrupted")
    assert list(tmp_path.iterdir()) == []
