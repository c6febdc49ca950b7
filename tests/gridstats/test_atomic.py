"""The one atomic writer behind every gridstats output."""

import errno
import os

import pytest

import gridstats._atomic as atomic
from gridstats import GridstatsOutputError
from gridstats._atomic import atomic_write, output_error, write_bytes


def test_a_failure_in_the_block_leaves_the_earlier_file_and_no_temporary(tmp_path):
    target = tmp_path / "report.html"
    target.write_bytes(b"earlier, complete")
    with pytest.raises(RuntimeError, match="half way"):
        with atomic_write(target) as f:
            f.write(b"new and ")
            raise RuntimeError("half way")
    assert target.read_bytes() == b"earlier, complete"
    assert [p.name for p in tmp_path.iterdir()] == ["report.html"]


def test_success_replaces_the_file_with_the_permissions_of_a_new_one(tmp_path):
    target = tmp_path / "s.csv"
    target.write_bytes(b"old")
    old = os.umask(0o027)
    try:
        assert write_bytes(b"new", target) == target
        fresh = write_bytes(b"x", tmp_path / "fresh.csv")
    finally:
        os.umask(old)
    assert target.read_bytes() == b"new"
    # 0o666 less the umask, like open(); not mkstemp's 0o600
    assert (fresh.stat().st_mode & 0o777) == 0o640
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fresh.csv", "s.csv"]


def test_a_full_disk_names_the_path_the_free_space_and_what_to_do(tmp_path, monkeypatch):
    real = atomic._fdopen

    class Full:
        def __init__(self, fd, mode):
            self._f = real(fd, mode)

        def write(self, b):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._f.close()

    monkeypatch.setattr(atomic, "_fdopen", Full)
    target = tmp_path / "scores.parquet"
    with pytest.raises(GridstatsOutputError) as info:
        write_bytes(b"table", target)
    msg = str(info.value)
    assert msg.startswith(f"could not write {target}: expected room for it, got a full disk (")
    assert " free in " in msg and msg.endswith("free some space there or write to another disk")
    assert info.value.errno == errno.ENOSPC and "[Errno" not in msg
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "code, words",
    [(errno.EACCES, "permission denied"), (errno.EROFS, "read-only file system"),
     (errno.EISDIR, "an existing directory there"), (errno.EIO, "Input/output error")],
)  # fmt: skip
def test_other_write_errors_say_what_happened(tmp_path, code, words):
    err = output_error(OSError(code, os.strerror(code)), tmp_path / "x.png")
    assert isinstance(err, OSError) and err.errno == code
    assert str(err).startswith(f"could not write {tmp_path / 'x.png'}: ") and words in str(err)


def test_a_directory_in_the_way_is_an_output_error_and_is_left_alone(tmp_path):
    (tmp_path / "grid_sacs.png").mkdir()
    with pytest.raises(GridstatsOutputError, match="an existing directory there"):
        write_bytes(b"png", tmp_path / "grid_sacs.png")
    assert (tmp_path / "grid_sacs.png").is_dir() and len(list(tmp_path.iterdir())) == 1
