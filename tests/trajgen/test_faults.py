"""Fault injection for trajgen: each fault is reproduced, then shown handled (issue 13, "Nothing lost, nothing
silent"). Exit status: 0 ok, 1 runtime failure, 2 invalid input, 128 + N after signal N."""

import contextlib
import errno
import fcntl
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from unittest import mock

import pytest
import typer

import trajgen.cli
from trajgen.cli import main
from trajgen.config import EnvConfig, GenerationConfig
from trajgen.dataset import generate, load_manifest, validate
from trajgen.dataset.lock import holder_record

pytestmark = pytest.mark.faults

CLI = [sys.executable, "-m", "trajgen"]
KIN = ["--backend", "kinematic", "--shards", "4", "--per-shard", "5", "--steps", "12", "-q"]


def run(*args, env=None, timeout=120):
    """The CLI in its own process (a real exit status, a real traceback if there were one)."""
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout, env=env)


_COMMAND = typer.main.get_command(trajgen.cli.app)  # what typer builds on every call (40 ms), built once


def cli(*args):
    """The CLI's ``main()`` in this process (fast: no interpreter start-up); returns (exit status, stdout, stderr)."""
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}  # main() installs its own
    argv, sys.argv = sys.argv, ["trajgen", *map(str, args)]
    out, err = io.StringIO(), io.StringIO()
    try:
        with (
            contextlib.redirect_stdout(out),
            contextlib.redirect_stderr(err),
            mock.patch.object(trajgen.cli, "app", lambda **kw: _COMMAND.main(prog_name="trajgen", **kw)),
        ):
            try:
                main()
                code = 0
            except SystemExit as exc:
                code = exc.code
    finally:
        sys.argv = argv
        for s, h in handlers.items():
            signal.signal(s, h)
    return code, out.getvalue(), err.getvalue()


def one_error_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("trajgen: error: ") and "Traceback" not in stderr, stderr
    return lines[0]


def leftovers(folder: Path) -> list[str]:
    """Temporary files and shard locks left in a dataset folder (the folder lock itself is meant to stay)."""
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*") if p.name != ".trajgen.lock")


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    out = tmp_path_factory.mktemp("faults") / "ds"
    cfg = GenerationConfig(env=EnvConfig(backend="kinematic", n_steps=12), n_shards=4, per_shard=5)
    generate(cfg, out)
    return out


@pytest.fixture
def copy(small, tmp_path):
    dst = tmp_path / "ds"
    shutil.copytree(small, dst)
    return dst


# --- 1. one writer per folder ----------------------------------------------------------------------------------

BARRIER_START = """
import sys, time
from pathlib import Path
from trajgen.cli import main
barrier = Path(sys.argv[1])
while not barrier.exists():
    time.sleep(0.001)
sys.argv = ["trajgen", *sys.argv[2:]]
main()
"""


def test_two_synchronised_writers_one_wins_the_other_exits_1_naming_it(tmp_path):
    # before: 1 of 22 synchronised starts had both exit 0, one having written nothing of its own
    out, barrier = tmp_path / "ds", tmp_path / "go"
    big = ["--backend", "kinematic", "--shards", "4", "--per-shard", "1000", "--steps", "100", "-q"]
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", BARRIER_START, str(barrier), "generate", "--out", str(out), *big, "--seed", str(seed)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        for seed in (1, 2)
    ]
    time.sleep(1.5)  # both have imported trajgen and wait at the barrier
    barrier.touch()
    results = [(p.wait(timeout=120), p.stderr.read()) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes in ([0, 1], [0, 2]), results  # never both 0
    winner = next(i for i, (code, _) in enumerate(results) if code == 0)
    line = one_error_line(results[1 - winner][1])
    if codes == [0, 1]:  # the loser met the lock (what a synchronised start gives, unless the load delays it)
        assert f"{out} is being written by pid {procs[winner].pid} on " in line and " since 20" in line
        assert line.endswith("wait for it to finish, or choose another --out")
    else:  # the loser came after the winner had finished, and met its dataset
        assert f"{out} already holds another dataset" in line
    assert load_manifest(out)["seed"] == (1, 2)[winner] and validate(out) == []


@contextlib.contextmanager
def held(out: Path, *, shared: bool, command: str):
    """The folder lock held as another trajgen process would hold it: its own open file description of
    ``.trajgen.lock`` (flock conflicts between descriptions, also within one process) and its record."""
    fd = os.open(out / ".trajgen.lock", os.O_RDWR | os.O_CREAT | os.O_APPEND)
    try:
        fcntl.flock(fd, (fcntl.LOCK_SH if shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
        os.ftruncate(fd, 0)
        os.write(fd, (json.dumps(holder_record("shared" if shared else "exclusive", command)) + "\n").encode())
        yield
    finally:
        os.close(fd)


def test_a_held_lock_refuses_other_writers_at_once_and_shard_jobs_share_theirs(copy):
    common = ["--out", copy, *KIN]
    with held(copy, shared=False, command="trajgen generate (held by the test)"):  # a whole-dataset writer
        p = run("generate", *common)  # once in a process of its own
        line = one_error_line(p.stderr)
        assert p.returncode == 1 and line == (
            f"trajgen: error: {copy} is being written by pid {os.getpid()} on {socket.gethostname()} since "
            f"{line.split(' since ')[1].split(' ')[0]} (trajgen generate (held by the test)); "
            "wait for it to finish, or choose another --out"
        )
        for args in (["generate", *common, "--shard-range", "0:2"], ["manifest", copy], ["card", copy]):
            code, _, err = cli(*args)
            assert code == 1 and f"pid {os.getpid()} on " in one_error_line(err), (args, err)
    with held(copy, shared=True, command="trajgen generate --shard-range 0:1 (test)"):  # a shard-range job
        p = run("generate", *common, "--shard-range", "2:4")
        assert p.returncode == 0, p.stderr  # shard jobs run side by side
        for args in (["generate", *common], ["manifest", copy]):
            code, _, err = cli(*args)
            assert code == 1 and "(trajgen generate --shard-range 0:1 (test))" in one_error_line(err), (args, err)


def test_the_lock_file_upsets_neither_the_folder_check_nor_validate(copy):
    assert (copy / ".trajgen.lock").is_file()
    assert validate(copy) == []
    code, _, err = cli("generate", "--out", copy, *KIN)
    assert code == 0 and "kept 4 verified" in err


# --- 2. malformed files: one line, exit 2 ---------------------------------------------------------------------


def test_a_binary_manifest_is_one_line_exit_2_and_generate_names_the_repair(copy):
    # before: UnicodeDecodeError tracebacks in validate and info; generate advised deleting the dataset
    (copy / "manifest.json").write_bytes(b"\x83\xff\x00\x89PNG")
    p = run("validate", copy)  # a real process: no traceback anywhere
    assert p.returncode == 2 and one_error_line(p.stderr) == (
        f"trajgen: error: {copy}/manifest.json (the manifest) is corrupted (not UTF-8 text); "
        f"rebuild it with `trajgen manifest {copy}`"
    )
    for cmd in ("info", "card"):
        code, _, err = cli(cmd, copy)
        assert code == 2 and "is corrupted (not UTF-8 text)" in one_error_line(err)
    code, _, err = cli("generate", "--out", copy, *KIN)
    assert code == 2 and one_error_line(err).endswith(
        f"the shards and receipts are intact: rebuild it with `trajgen manifest {copy}`"
    )
    assert cli("manifest", copy)[0] == 0 and validate(copy) == []  # the advice works


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("shards", 5, "shards: expected a list, got 5"),
        ("T", "x", "T: expected an integer, got 'x'"),
        ("coverage", None, "coverage: expected a JSON object, got None"),
        ("config", [], "config: config section GenerationConfig: expected a mapping, got []"),
        ("splits", {"train": {"n_shards": "3"}}, "splits.train: expected the key(s) n_trajectories, got none"),
        ("fields", {"x": {"dtype": "float99", "shape": []}}, "fields.x.dtype: expected a numpy dtype name"),
        ("shards", [{"path": "a"}], "shards[0]: expected the key(s) split, index"),
        ("versions", {"numpy": 2}, "versions.numpy: expected a string, got 2"),
        ("dt", True, "dt: expected a number, got True"),
    ],
)
def test_wrong_typed_manifest_fields_are_one_line_exit_2(copy, key, value, message):
    # before: TypeError / KeyError / AttributeError tracebacks
    m = json.loads((copy / "manifest.json").read_text())
    m[key] = value
    (copy / "manifest.json").write_text(json.dumps(m))
    for cmd in ("info", "validate", "card"):
        code, _, err = cli(cmd, copy)
        assert code == 2 and message in one_error_line(err), (cmd, err)


def test_every_mutation_of_a_manifest_is_one_line(copy):
    """A small fuzz: every key (to depth 2) deleted or set to each other JSON type."""
    good = json.loads((copy / "manifest.json").read_text())
    values = [None, 7, "x", [], {}, True, 1.5]
    cases = []
    for k, v in good.items():
        cases += [(k, None, True)] + [(k, (w,), False) for w in values]
        if isinstance(v, dict):
            for k2 in v:
                cases += [((k, k2), None, True)] + [((k, k2), (w,), False) for w in values]
    seen = 0
    for path, value, delete in cases:
        m = json.loads(json.dumps(good))
        parent, leaf = (m, path) if isinstance(path, str) else (m[path[0]], path[1])
        if delete:
            del parent[leaf]
        else:
            parent[leaf] = value[0]
        (copy / "manifest.json").write_text(json.dumps(m))
        code, _, err = cli("info", copy)
        if code:
            assert code == 2 and "manifest.json" in one_error_line(err), (path, value, err)
            seen += 1
    assert seen > 100  # most mutations are refused; the others (a different name, ...) are still valid


@pytest.mark.parametrize("content", [b"\xff\xfe\x00", b"[1, 2]", b'{"split": 5}', b"{"])
def test_a_malformed_receipt_is_remade_with_a_note(copy, content):
    receipt = copy / "_shards" / "train-00001-of-00003.parquet.json"
    before = receipt.read_bytes()
    receipt.write_bytes(content)
    code, _, err = cli("manifest", copy)  # the manifest cannot vouch for that shard
    assert code == 2 and "1 shard(s) missing or corrupted, e.g. train/train-00001-of-00003.parquet" in one_error_line(err)
    code, _, err = cli("generate", "--out", copy, *KIN)
    assert code == 0 and f"trajgen: note: {receipt} " in err and "its shard is made again" in err
    assert "made 1 shard(s), kept 3" in err and receipt.read_bytes() == before and validate(copy) == []


@pytest.mark.parametrize("content", [b"\x00\x9f", b"[]", b'{"n_shards": "x"}'])
def test_a_malformed_saved_config_is_one_line_for_manifest_and_rewritten_by_generate(copy, content):
    saved = copy / "_shards" / "config.json"
    before = saved.read_bytes()
    saved.write_bytes(content)
    code, _, err = cli("manifest", copy)
    assert code == 2 and f"rerun `trajgen generate --out {copy}` with the dataset's options" in one_error_line(err)
    code, _, err = cli("generate", "--out", copy, *KIN)
    assert code == 0 and "rewritten from these options" in err and saved.read_bytes() == before


@pytest.mark.parametrize(
    "content, message",
    [
        (b"\x89\x00", "--config: cfg.json is not valid JSON (not UTF-8 text)"),
        (b"[1]", "--config: expected a JSON object, got list"),
        (b'{"env": 5}', "config section env: expected a mapping, got 5"),
    ],
)
def test_a_bad_config_file_is_exit_2(tmp_path, monkeypatch, content, message):
    monkeypatch.chdir(tmp_path)
    Path("cfg.json").write_bytes(content)
    code, _, err = cli("generate", "--out", "new", "--config", "cfg.json")
    assert code == 2 and message in one_error_line(err) and not Path("new").exists()
    Path("adir").mkdir()
    code, _, err = cli("generate", "--out", "new", "--config", "adir")
    assert code == 2 and one_error_line(err) == "trajgen: error: --config: expected a JSON file, got adir which is a folder"


# --- 3. a full disk --------------------------------------------------------------------------------------------


@contextlib.contextmanager
def small_tmpfs(path: Path, size: str = "2m"):
    """A tmpfs of ``size`` at ``path`` (root only); None where mounting is not permitted."""
    path.mkdir()
    ok = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
    try:
        yield path if ok.returncode == 0 else None
    finally:
        if ok.returncode == 0:
            subprocess.run(["umount", str(path)], check=True)


@pytest.mark.parametrize("fmt, ext", [("parquet", "parquet"), ("hdf5", "h5")])
def test_a_full_disk_is_one_line_exit_1_and_a_rerun_resumes(tmp_path, monkeypatch, fmt, ext):
    # before: hdf5 segfaulted (exit 139) with 46 lines of HDF5 errors; parquet exited 1
    args = ["--backend", "kinematic", "--shards", "4", "--per-shard", "500", "--steps", "100", "--format", fmt, "-q"]
    with small_tmpfs(tmp_path / "mnt") as mnt:
        if mnt is not None:  # a real full disk: 2 MB hold one shard of about 0.8 MB and the margin
            out = mnt / "ds"
            p = run("generate", "--out", out, *args)
            code, err = p.returncode, p.stderr
        else:  # not root (CI): the writer meets ENOSPC in the middle of its second shard
            import trajgen.dataset.shards as shards
            from trajgen.dataset.atomic import atomic_write

            out, real, calls = tmp_path / "ds", shards.write_bytes, []

            def full_disk(path, data):
                calls.append(path)
                if len(calls) < 2:
                    return real(path, data)
                with atomic_write(path) as f:
                    f.write(data[: len(data) // 2])
                    raise OSError(errno.ENOSPC, "No space left on device")

            monkeypatch.setattr(shards, "write_bytes", full_disk)
            code, _, err = cli("generate", "--out", out, *args)
        line = one_error_line(err)
        assert code == 1 and line.startswith(f"trajgen: error: no space left on device writing {out}/train/train-0000")
        assert " MB free on " in line and line.endswith("; free space or choose another --out")
        assert leftovers(out) == []  # no temporary file
        made = sorted(p.name for p in (out / "train").iterdir())
        assert made and all((out / "_shards" / f"{n}.json").is_file() for n in made)  # earlier shards intact
        if mnt is not None:
            subprocess.run(["mount", "-o", "remount,size=20m", str(mnt)], check=True)  # space freed
        else:
            monkeypatch.undo()
        code, _, err = cli("generate", "--out", out, *args)
        assert code == 0 and f"kept {len(made)} verified" in err and validate(out) == []


# --- 5. a rerun of a finished dataset writes nothing --------------------------------------------------------------


def _snapshot(folder: Path) -> dict:
    return {str(p): (p.stat().st_mtime_ns, p.stat().st_ino) for p in folder.rglob("*") if p.name != ".trajgen.lock"}


def test_a_rerun_of_a_finished_dataset_writes_nothing(copy):
    before = _snapshot(copy)
    code, out, err = cli("generate", "--out", copy, *KIN)
    assert code == 0 and "kept 4 verified" in err and out.strip() == f"{copy}/manifest.json"
    assert _snapshot(copy) == before  # config.json, manifest and card not rewritten, nothing added


@contextlib.contextmanager
def read_only(folder: Path):
    """``folder`` made read-only for this process for real: a read-only bind mount as root, chmod otherwise."""
    if os.geteuid() != 0:
        subprocess.run(["chmod", "-R", "a-w", str(folder)], check=True)
        try:
            yield folder
        finally:
            subprocess.run(["chmod", "-R", "u+w", str(folder)], check=True)
        return
    view = folder.with_name(folder.name + "-ro")
    view.mkdir()
    bind = subprocess.run(["mount", "--bind", str(folder), str(view)], capture_output=True)
    if bind.returncode != 0:
        pytest.skip("root ignores permissions and may not mount here: no way to make a folder read-only")
    try:
        subprocess.run(["mount", "-o", "remount,ro,bind", str(view)], check=True)
        yield view
    finally:
        subprocess.run(["umount", str(view)], check=True)


@pytest.mark.parametrize("with_lock_file", [True, False])
def test_a_rerun_on_a_read_only_finished_dataset_succeeds(copy, with_lock_file):
    # before: PermissionError / EROFS rewriting _shards/config.json, exit 1
    if not with_lock_file:
        (copy / ".trajgen.lock").unlink()  # e.g. a dataset copied without hidden files
    with read_only(copy) as ro:
        assert not os.access(ro, os.W_OK) or os.geteuid() == 0  # (root: os.access ignores a ro mount)
        with pytest.raises(OSError):
            (ro / "probe").write_text("x")  # really read-only for this process
        code, out, err = cli("generate", "--out", ro, *KIN)
        assert code == 0 and "kept 4 verified" in err and out.strip() == f"{ro}/manifest.json", err
        code, _, err = cli("card", ro)  # a command that must write fails in one line
        assert code == 1 and one_error_line(err).startswith(f"trajgen: error: cannot write {ro}/README.md: ")


# --- 6. signals ---------------------------------------------------------------------------------------------------

# about 1 s a shard; 4 shards on 2 workers, so that even a test process the machine's load delays for a while
# finds the generation still running when it sends its signal
SLOW = ["--backend", "kinematic", "--shards", "4", "--per-shard", "200", "--steps", "1000", "--workers", "2", "-q"]


def _children(pid: int) -> list[int]:
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has exited
    except OSError:
        return False


def _start_and_wait_for_shards(out: Path, env: dict):
    proc = subprocess.Popen([*CLI, "generate", "--out", str(out), *SLOW], stderr=subprocess.PIPE, text=True, env=env)
    deadline = time.monotonic() + 60
    # both workers hold their shard's lock: both shards are in progress
    while len(list((out / "_shards").glob(".*.lock"))) < 2 and time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.02)
    kids = _children(proc.pid)
    assert len(kids) >= 2, kids  # the two workers (and multiprocessing's resource tracker)
    return proc, kids


def _gone_within(pids: list[int], seconds: float) -> list[int]:
    deadline = time.monotonic() + seconds
    while (alive := [p for p in pids if _alive(p)]) and time.monotonic() < deadline:
        time.sleep(0.05)
    return alive


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc to find the worker processes")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_a_signalled_generation_leaves_no_process_and_no_temporary_file(tmp_path, sig):
    # before: SIGTERM or SIGKILL left both workers and the Manager process running forever
    out, tmpdir = tmp_path / "ds", tmp_path / "tmp"
    tmpdir.mkdir()
    proc, kids = _start_and_wait_for_shards(out, {**os.environ, "TMPDIR": str(tmpdir)})
    assert proc.poll() is None
    proc.send_signal(sig)
    code = proc.wait(timeout=30)
    assert _gone_within(kids, 8.0) == []  # SIGKILL: the workers notice by themselves that their parent is gone
    if sig == signal.SIGTERM:
        assert code == 143 and proc.stderr.read().strip() == "trajgen: interrupted; rerun the same command to resume"
    else:
        assert code == -signal.SIGKILL
    assert leftovers(out) == [] and list(tmpdir.iterdir()) == []  # no temporary file, no shard lock, nothing in TMPDIR
    assert not (out / "manifest.json").exists()
    cfg = GenerationConfig(env=EnvConfig(backend="kinematic", n_steps=1000), n_shards=4, per_shard=200)
    assert generate(cfg, out)["manifest"] is not None and validate(out) == []  # the rerun resumes
