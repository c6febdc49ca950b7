import errno
import fcntl
import json
import os

import pytest

from trajgen.dataset.atomic import ACTIVE_TEMPS, atomic_write, temp_path, write_json
from trajgen.dataset.lock import FOLDER_LOCK, file_lock, folder_lock, is_locked, read_holders
from trajgen.errors import DatasetError, LockHeldError, NoSpaceError


@pytest.mark.parametrize("exc", [KeyboardInterrupt, SystemExit, ValueError])
def test_atomic_write_leaves_the_old_file_and_no_temporary_on_any_exception(tmp_path, exc):
    path = tmp_path / "f.json"
    write_json(path, {"old": 1})
    with pytest.raises(exc):
        with atomic_write(path) as f:
            f.write(b"half")
            assert temp_path(path).exists() and temp_path(path) in ACTIVE_TEMPS
            raise exc()
    assert json.loads(path.read_text()) == {"old": 1}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.json"] and not ACTIVE_TEMPS


def test_atomic_write_turns_a_full_disk_into_one_error_and_refuses_a_folder(tmp_path):
    with pytest.raises(NoSpaceError, match=rf"^no space left on device writing {tmp_path}/x \(.* MB free on /"):
        with atomic_write(tmp_path / "x"):
            raise OSError(errno.ENOSPC, "No space left on device")
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "d").mkdir()
    with pytest.raises(DatasetError, match=f"expected a file, got {tmp_path}/d which is a folder"):
        write_json(tmp_path / "d", {})


def test_folder_lock_conflicts_with_another_description_and_nests_in_its_process(tmp_path):
    with folder_lock(tmp_path, command="first"):
        with folder_lock(tmp_path, shared=True):  # this process already holds it: nested, no conflict
            pass
        assert [r["command"] for r in read_holders(tmp_path / FOLDER_LOCK)] == ["first"]
        fd = os.open(tmp_path / FOLDER_LOCK, os.O_RDONLY)  # what another process would open
        with pytest.raises(BlockingIOError):
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        os.close(fd)
    assert (tmp_path / FOLDER_LOCK).read_bytes() == b""  # the last holder cleared its record
    fd = os.open(tmp_path / FOLDER_LOCK, os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_SH)
    try:
        with folder_lock(tmp_path, shared=True):  # shared holders coexist
            pass
        with pytest.raises(LockHeldError, match=f"^{tmp_path} is being written by "):
            with folder_lock(tmp_path):
                pass
    finally:
        os.close(fd)


def test_file_lock_is_removed_on_release_and_a_busy_one_is_reported(tmp_path):
    path = tmp_path / ".x.lock"
    with file_lock(path, wait=False) as held:
        assert held is True and is_locked(path)
        assert read_holders(path)[0]["pid"] == os.getpid()
        fd = os.open(path, os.O_RDWR)
        with pytest.raises(BlockingIOError):
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.close(fd)
    assert not path.exists() and not is_locked(path)
    path.write_text("")  # a stale file left by a killed holder is no lock
    assert not is_locked(path)
    with file_lock(path, wait=False) as held:
        assert held is True
