"""Bad step files and environment ids: one line, exit 2 at the command line, a typed error in Python."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from gridnav import EnvError, StepFileError, load_step_function, make_env

# one worker trains the fixture network (conftest) and runs every test that needs it
pytestmark = pytest.mark.xdist_group("gridnav")

BIN = Path(sys.executable).parent


class _Tiny(torch.nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x


def _with_header(path, header):
    torch.jit.save(torch.jit.script(_Tiny()), str(path), _extra_files={"meta.json": json.dumps(header)})
    return path


@pytest.fixture
def bad_files(tmp_path, step_file):
    extra = {"meta.json": ""}
    torch.jit.load(str(step_file), _extra_files=extra)
    good = json.loads(extra["meta.json"])
    (tmp_path / "junk.pt").write_bytes(b"not a zip archive at all")
    torch.jit.save(torch.jit.script(_Tiny()), str(tmp_path / "headerless.pt"))
    return {
        "version": (_with_header(tmp_path / "v2.pt", dict(good, version=2)), "expected step-function format version 1, got 2"),
        "format": (_with_header(tmp_path / "other.pt", dict(good, format="other")), "expected a step-function file"),
        "junk": (tmp_path / "junk.pt", "expected a TorchScript step-function file, got one torch cannot load"),
        "headerless": (tmp_path / "headerless.pt", "expected a TorchScript file with a meta.json header"),
        "missing": (tmp_path / "nothing.pt", "expected a step-function file, got nothing"),
        "folder": (tmp_path, "expected a step-function file, got a folder"),
        "incomplete": (_with_header(tmp_path / "short.pt", {"format": "slgcm-step-function", "version": 1}),
                       "expected a complete step-function header"),
    }


CLI_CASES = ("version", "junk")  # the console script on "version", gridnav.cli.main in this process on "junk"


def _in_process(argv, capsys):
    """``gridnav ARGV`` in this process (a process each costs 2 s of imports): (exit status, stdout, stderr)."""
    from gridnav.cli import main

    try:
        main(argv)
        code = 0
    except SystemExit as exc:
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("case", ["version", "format", "junk", "headerless", "missing", "folder", "incomplete"])
def test_a_bad_step_file_is_one_line_and_exit_2(bad_files, case, capsys):
    path, msg = bad_files[case]
    with pytest.raises(StepFileError, match=msg):
        load_step_function(path)
    if case not in CLI_CASES:  # a process each costs 2 s of imports: the CLI on two of them
        return
    if case == "version":
        p = subprocess.run([str(BIN / "gridnav"), "info", str(path)], capture_output=True, text=True)
        code, err = p.returncode, p.stderr
    else:
        code, _, err = _in_process(["info", str(path)], capsys)
    assert code == 2, err
    assert "Traceback" not in err and err.strip().count("\n") == 0
    assert err.startswith("gridnav: error: expected") and msg in err


def test_info_prints_the_header(step_file, capsys):
    code, out, err = _in_process(["info", str(step_file)], capsys)
    assert code == 0, err
    assert "step function v1, egocentric input (3), LSTM 16, linear layer 32" in out
    assert "dt 0.1 s" in out and "seed 7, step 20" in out


@pytest.mark.parametrize("env_id", ["trajgen/NoSuchArena-v0", "nosuchmodule:trajgen/HuskySquare-v0"])
def test_an_unregistered_environment_id_is_a_typed_error(env_id):
    with pytest.raises(EnvError, match=f"expected a registered Gymnasium environment id, got '{env_id}'"):
        make_env(env_id)


@pytest.mark.parametrize("args,msg", [
    ([], "expected --data DIR (a dataset to export activations over) or --step-function OUT.pt, got neither"),
    (["--step-function", "{tmp}/no/step.pt"], "expected an existing directory for {tmp}/no/step.pt, got none"),
    (["--step-function", "{tmp}/step.pt", "--data", "{tmp}/nodata"], "expected a dataset directory"),
])
def test_slgcm_export_bad_step_function_input_is_exit_2(checkpoint, tmp_path, monkeypatch, args, msg):
    args = [a.format(tmp=tmp_path) for a in args]
    if not args:  # the console script once; the app in this process otherwise (2 s of imports a process)
        p = subprocess.run([str(BIN / "slgcm-export"), str(checkpoint), *args], capture_output=True, text=True,
                           cwd=tmp_path)
        code, err = p.returncode, p.stderr
    else:
        from typer.testing import CliRunner

        from slgcm.outputs.cli import export_app

        monkeypatch.chdir(tmp_path)
        r = CliRunner().invoke(export_app, [str(checkpoint), *args])
        code, err = r.exit_code, r.stderr
    assert code == 2 and "Traceback" not in err and err.strip().count("\n") == 0, err
    assert msg.format(tmp=tmp_path) in err
