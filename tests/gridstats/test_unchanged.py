"""Golden values: the scores, tables, files and messages of gridstats, recorded before the issue-14 refactor (and again for the border fix of issue 15).

A fixed, seeded population (grid, border, head-direction, place, smooth, noise and degenerate units, some NaN
positions and activations) goes through the Python API (``score``, ``shuffle_thresholds``, ``null_thresholds``,
``ratemaps``) and through the ``gridstats`` command (``score`` to Parquet and CSV, ``report``, ``--help`` of
every command, and the one-line errors with their exit statuses). Everything is compared with what
``tests/gridstats/golden/`` holds, bit for bit (same host: float sums are not reordered by a refactor that
keeps the arithmetic). Metadata may gain keys, nothing else may change, except for the additions listed in
``ADDED_COLUMNS`` (new columns of every score table, issue 15): they are checked to be there, then taken out,
and what is left is compared with the recording bit for bit (the CSV's hash is of the file without them).

Record again (only for a deliberate change of behaviour, said in the commit)::

    .venv/bin/python tests/gridstats/test_unchanged.py --record
"""

from __future__ import annotations

import base64
import contextlib
import hashlib
import io
import json
import math
import os
import re
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).parent / "golden"
EXT = ((-1.0, 1.0), (-1.0, 1.0))
T = 24_000
NULL_UNITS = 48
# Columns added to every score table after the recording (issue 15, item 4: hexagonality beside gridness).
ADDED_COLUMNS = ("hex_p2", "hex_p4", "hex_p6", "hex_share")
# Added to the command after the recording (issue 15): the figure of hex_share, the hex_share column of the
# report's table, the --key option (in every command's --help) and source.key in the metadata.
ADDED_FIGURE = "hex_share_histogram"
ADDED_REPORT_COLUMN = "hex_share"
ADDED_OPTION = "--key"


# ---------------------------------------------------------------------------------------------- the data
def _walk(rng, n, L=1.0, speed=0.6, dt=0.02):
    turn = rng.normal(0.0, 0.3, n)
    theta = np.cumsum(turn) + rng.uniform(0, 2 * np.pi)
    step = speed * dt * np.stack([np.cos(theta), np.sin(theta)], axis=1) * rng.rayleigh(1.0, (n, 1))
    p = np.cumsum(step, axis=0) + rng.uniform(-L, L, 2)
    p = np.abs(np.mod(p + L, 4 * L) - 2 * L) - L
    return p, np.mod(theta, 2 * np.pi)


def _hex(x, y, spacing, orientation, phase):
    k = 4 * np.pi / (np.sqrt(3) * spacing)
    out = 0.0
    for j in range(3):
        a = np.radians(orientation + 30 + 60 * j)
        out = out + np.cos(k * (np.cos(a) * (x - phase[0]) + np.sin(a) * (y - phase[1])))
    return out


def make_data():
    """Positions (T, 2), headings (T,), activations (T, U) float32 and a null network (T, NULL_UNITS)."""
    rng = np.random.default_rng(20240614)
    pos, hd = _walk(rng, T)
    x, y = pos[:, 0], pos[:, 1]
    units = []
    for i in range(70):  # hexagonal grids; a third of them signed (a linear read-out), all a little noisy
        g = _hex(x, y, rng.uniform(0.35, 0.8), rng.uniform(0, 60), rng.uniform(-1, 1, 2))
        g = g - 0.5 if i % 3 == 0 else np.maximum(g, 0)
        units.append(g + rng.normal(0, 0.15, T))
    walls = (x + 1, 1 - x, y + 1, 1 - y)
    for i in range(40):  # border cells on one wall
        units.append(np.exp(-walls[i % 4] / rng.uniform(0.06, 0.2)) + rng.normal(0, 0.05, T))
    for _ in range(40):  # head-direction cells
        units.append(np.exp(rng.uniform(1, 6) * (np.cos(hd - rng.uniform(0, 2 * np.pi)) - 1)) + rng.normal(0, 0.05, T))
    for _ in range(30):  # place cells
        c = rng.uniform(-0.8, 0.8, 2)
        units.append(np.exp(-((x - c[0]) ** 2 + (y - c[1]) ** 2) / (2 * rng.uniform(0.15, 0.4) ** 2)))
    for _ in range(30):  # smooth random maps
        f = sum(np.cos(rng.uniform(1, 5) * (np.cos(a) * x + np.sin(a) * y) + rng.uniform(0, 6.3))
                for a in rng.uniform(0, np.pi, 4))  # fmt: skip
        units.append(f + rng.normal(0, 0.3, T))
    for _ in range(40):  # noise
        units.append(rng.uniform(0, 1, T))
    sq = np.cos(2 * np.pi * x / 0.5) + np.cos(2 * np.pi * y / 0.5)
    holes = units[0].copy()
    holes[rng.random(T) < 0.1] = np.nan
    sparse = (rng.random(T) < 0.002).astype(np.float64)
    units += [np.ones(T), np.zeros(T), np.full(T, np.nan), holes, sparse, sq, 1e6 * units[1]]
    act = np.stack(units, axis=1).astype(np.float32)
    pos = pos.astype(np.float32)
    pos[rng.choice(T, 20, replace=False)] = np.nan
    hd = hd.astype(np.float32)
    hd[rng.choice(T, 5, replace=False)] = np.nan
    null = np.stack([rng.normal(0, 1, T) for _ in range(NULL_UNITS)], axis=1).astype(np.float32)
    return pos, hd, act, null


# ----------------------------------------------------------------------------------------- observation
def _table(prefix, table, arrays, doc):
    for name in table.column_names:
        arr = np.asarray(table[name].to_numpy(zero_copy_only=False))
        arrays[f"{prefix}/{name}"] = arr.astype(str) if arr.dtype == object else arr  # the class column
    doc[f"{prefix}/columns"] = table.column_names
    meta = json.loads(table.schema.metadata[b"gridstats"])
    doc[f"{prefix}/versions"] = sorted(meta.pop("versions"))  # the version numbers belong to the host
    doc[f"{prefix}/metadata"] = meta


def _caught(fn, *args, **kw):
    """(result, [warning messages]) of fn."""
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        out = fn(*args, **kw)
    return out, [f"{type(x.message).__name__}: {x.message}" for x in w]


def _error(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            fn(*args, **kw)
        except Exception as exc:
            return f"{type(exc).__name__}: {exc}"
    return "no error"


def _shuffle_doc(sh):
    return {
        "seed": sh["seed"], "n_shuffles": sh["n_shuffles"], "min_shift": sh["min_shift"],
        "shifts": [int(s) for s in sh["shifts"]], "shifts_dtype": str(np.asarray(sh["shifts"]).dtype),
        "settings": sh["settings"], "keys": sorted(sh),
        "population": {k: {str(p): v for p, v in d.items()} for k, d in sh["population"].items()},
        "per_unit_keys": {k: sorted(d) for k, d in sh["per_unit"].items()},
    }  # fmt: skip


def observe_api():
    import gridstats as gs

    pos, hd, act, null_act = make_data()
    arrays, doc = {}, {}
    t, w = _caught(gs.score, pos, hd, act, extent=EXT)
    _table("score_default", t, arrays, doc)
    doc["score_default/warnings"] = w

    kw = dict(bins=20, extent=EXT, sigma=1.0, min_occupancy=2, hd_bins=24, nan_mode="zero", min_max=True)
    nt, w = _caught(gs.score, pos, hd, null_act, **kw)
    doc["null_table/warnings"] = w
    null = gs.null_thresholds(nt)
    doc["null_thresholds"] = {k: {str(p): v for p, v in d.items()} for k, d in null.items()}
    merged = gs.merge_null_thresholds(null, gs.null_thresholds(t))
    doc["merged_null"] = {k: {str(p): v for p, v in d.items()} for k, d in merged.items()}
    sh, w = _caught(gs.shuffle_thresholds, pos, hd, act, n_shuffles=10, seed=3, **kw)
    doc["shuffle/warnings"] = w
    doc["shuffle"] = _shuffle_doc(sh)
    for k, d in sh["per_unit"].items():
        for p, v in d.items():
            arrays[f"shuffle/per_unit/{k}/{p}"] = np.asarray(v)
    t, w = _caught(gs.score, pos, hd, act, null=null, shuffle=sh, source={"what": "golden"}, **kw)
    _table("score_null_shuffle", t, arrays, doc)
    doc["score_null_shuffle/warnings"] = w

    # Rectangular bins, no headings, the extent from the positions, a custom bar; float64 activations.
    th = gs.Thresholds(grid_score=0.3, null_percentile=99)
    sh2, w = _caught(gs.shuffle_thresholds, pos, None, act[:, :60].astype(np.float64), n_shuffles=4, seed=1,
                     bins=(16, 20), min_shift=100, percentiles=(95, 99, 50))  # fmt: skip
    doc["shuffle_rect"] = _shuffle_doc(sh2)
    doc["shuffle_rect/warnings"] = w
    t, w = _caught(gs.score, pos, None, act[:, :60].astype(np.float64), bins=(16, 20), thresholds=th, shuffle=sh2)
    _table("score_rect", t, arrays, doc)
    doc["score_rect/warnings"] = w

    # (N, steps) input
    t, w = _caught(gs.score, pos.reshape(8, -1, 2), hd.reshape(8, -1), act[:, 100:140].reshape(8, -1, 40), bins=12)
    _table("score_episodes", t, arrays, doc)
    doc["score_episodes/warnings"] = w

    for name, kwargs in {
        "default": dict(extent=EXT),
        "smooth": dict(bins=(12, 16), sigma=1.5, min_occupancy=3, extent=((-1.2, 1.0), (-0.9, 1.1))),
        "no_extent": dict(bins=10),
    }.items():
        (maps, occ), w = _caught(gs.ratemaps, pos, act[:, ::7], return_occupancy=True, **kwargs)
        arrays[f"ratemaps/{name}/maps"], arrays[f"ratemaps/{name}/occupancy"] = maps, occ
        doc[f"ratemaps/{name}/warnings"] = w
    m, w = _caught(gs.ratemaps, pos, act[:, 3], bins=8, extent=EXT)
    arrays["ratemaps/single"] = m
    doc["ratemaps/single/warnings"] = w

    small = (pos[:3000], hd[:3000], act[:3000, :5])
    sh3 = gs.shuffle_thresholds(*small, n_shuffles=2, bins=8, extent=EXT)
    errors = {
        "score bins=1": (gs.score, small, dict(bins=1)),
        "score bins=(3, 1.5)": (gs.score, small, dict(bins=(3, 1.5))),
        "score extent reversed": (gs.score, small, dict(extent=((1, 0), (0, 1)))),
        "score extent text": (gs.score, small, dict(extent="arena")),
        "score min_occupancy=0": (gs.score, small, dict(min_occupancy=0)),
        "score nan_mode": (gs.score, small, dict(nan_mode="nan")),
        "score sigma=-1": (gs.score, small, dict(sigma=-1.0)),
        "score sigma=nan": (gs.score, small, dict(sigma=float("nan"))),
        "score shuffle other sigma": (gs.score, small, dict(bins=8, extent=EXT, sigma=1.0, shuffle=sh3)),
        "score shuffle other nan_mode": (gs.score, small, dict(bins=8, extent=EXT, nan_mode="zero", shuffle=sh3)),
        "score shuffle other bins": (gs.score, small, dict(bins=9, extent=EXT, shuffle=sh3)),
        "score shuffle other extent": (gs.score, small, dict(bins=8, shuffle=sh3)),
        "score shuffle without settings": (gs.score, small, dict(shuffle={"per_unit": {}})),
        "score bad headings": (gs.score, (small[0], small[1][:10], small[2]), {}),
        "score bad activations": (gs.score, (small[0], small[1], small[2][:10]), {}),
        "shuffle n_shuffles=0": (gs.shuffle_thresholds, small, dict(n_shuffles=0)),
        "shuffle min_shift": (gs.shuffle_thresholds, small, dict(min_shift=2000)),
        "shuffle seed None": (gs.shuffle_thresholds, small, dict(seed=None)),
        "shuffle nan_mode": (gs.shuffle_thresholds, small, dict(nan_mode="nan")),
        "shuffle min_occupancy": (gs.shuffle_thresholds, small, dict(min_occupancy=0)),
        "shuffle bins": (gs.shuffle_thresholds, small, dict(bins=1)),
        "shuffle hd_bins=3": (gs.shuffle_thresholds, small, dict(hd_bins=3, n_shuffles=1)),
        "ratemaps bins": (gs.ratemaps, small[::2], dict(bins=1)),
        "ratemaps min_occupancy": (gs.ratemaps, small[::2], dict(min_occupancy=0)),
        "ratemaps extent": (gs.ratemaps, small[::2], dict(extent=((0, 0), (0, 1)))),
        "ratemaps sigma": (gs.ratemaps, small[::2], dict(sigma=-2)),
    }
    doc["errors"] = {name: _error(fn, *args, **kwargs) for name, (fn, args, kwargs) in errors.items()}
    return arrays, doc


def _write_inputs(d: Path):
    pos, hd, act, null_act = make_data()
    rng = np.random.default_rng(5)
    decoded = pos + rng.normal(0, 0.05, pos.shape).astype(np.float32)
    common = {"positions": pos.reshape(8, -1, 2), "headings": hd.reshape(8, -1), "extent": np.array(EXT)}
    np.savez(d / "acts.npz", activations=act.reshape(8, -1, act.shape[1]), decoded_positions=decoded.reshape(8, -1, 2),
             config=json.dumps({"seed": 1, "name": "golden"}), **common)  # fmt: skip
    np.savez(d / "null.npz", activations=null_act.reshape(8, -1, NULL_UNITS), **common)
    np.savez(d / "bad.npz", activations=act[:10])
    np.save(d / "plain.npy", act[:, :30])
    np.save(d / "plain.positions.npy", pos)
    (d / "fig.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 64)


def _run_main(args, env):
    """`gridstats ARGS` in this process: (exit status, stdout, stderr), as the console script runs it."""
    import signal
    import types

    import gridstats.cli as cli

    out, err = io.StringIO(), io.StringIO()
    old_argv, old_env = sys.argv, {k: os.environ.get(k) for k in env}
    old_term = signal.getsignal(signal.SIGTERM)
    sys.argv = ["gridstats", *args]
    # Click names the program after __main__'s package when Python runs one with -m (pytest does): the
    # console script has none.
    old_main = sys.modules["__main__"]
    sys.modules["__main__"] = types.ModuleType("__main__")
    os.environ.update(env)
    code = None
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                cli.main()
            except SystemExit as exc:
                code = exc.code
    finally:
        sys.argv = old_argv
        sys.modules["__main__"] = old_main
        signal.signal(signal.SIGTERM, old_term)
        for k, v in old_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return code, out.getvalue(), err.getvalue()


def observe_cli(d: Path):
    """Run the command on the files written into ``d``; the text outputs with ``d`` replaced by <d>."""
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    _write_inputs(d)
    env = {"COLUMNS": "100", "TERMINAL_WIDTH": "100", "NO_COLOR": "1"}
    arrays, doc = {}, {}

    def norm(text):
        return text.replace(str(d), "<d>")

    def run(name, *args):
        code, out, err = _run_main([str(a) for a in args], env)
        if name in ("help score", "help plot", "help report"):
            out = _help_without_added_option(out)
        if name == "plot":
            assert f"/{ADDED_FIGURE}.png" in out
            out = "".join(line for line in out.splitlines(keepends=True) if f"/{ADDED_FIGURE}." not in line)
        doc[f"cli/{name}"] = {"exit": code, "stdout": norm(out), "stderr": norm(err)}

    for cmd in ([], ["score"], ["plot"], ["report"]):
        run("help " + " ".join(cmd), *cmd, "--help")
    run("no arguments")
    run("score", "score", d / "acts.npz", "--out", d / "s.parquet", "--null", d / "null.npz", "--shuffles", 6,
        "--seed", 5, "--sigma", 1, "--bins", 24, "--nan-mode", "zero", "--hd-bins", 18)  # fmt: skip
    run("score csv", "score", d / "acts.npz", "--out", d / "s.csv", "--extent", "-1.1,1.1,-1,1.2")
    run("score npy", "score", d / "plain.npy", "--out", d / "p.parquet")
    for name in ("s.parquet", "p.parquet"):
        t = pq.read_table(d / name)
        _table(f"cli/{name}", t, arrays, doc)
        doc[f"cli/{name}/metadata"] = json.loads(norm(json.dumps(doc[f"cli/{name}/metadata"])))
    csv = (d / "s.csv").read_bytes()
    doc["cli/s.csv/sha256"] = hashlib.sha256(_csv_without_added(csv)).hexdigest()
    doc["cli/s.csv/columns"] = pacsv.read_csv(d / "s.csv").column_names
    run("report", "report", d / "acts.npz", "--out", d / "rep", "--null", d / "null.npz", "--shuffles", 4,
        "--top", 4, "--figure", d / "fig.png")  # fmt: skip
    rep = d / "rep"
    doc["cli/report/files"] = _without_added_figure(sorted(p.name for p in rep.iterdir()))
    doc["cli/report/summary.json"] = json.loads((rep / "summary.json").read_text())
    doc["cli/report/headline.txt"] = (rep / "headline.txt").read_text()
    doc["cli/report/png_sha256"] = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(rep.glob("*.png"))
                                    if p.stem != ADDED_FIGURE}  # fmt: skip
    added_png = "data:image/png;base64," + base64.b64encode((rep / f"{ADDED_FIGURE}.png").read_bytes()).decode()
    page = _report_without_additions((rep / "report.html").read_text(), added_png)
    # The page's JSON block holds the host's version numbers: keep all but their values.
    page = re.sub(r'("(?:gridstats|numpy|scipy|pyarrow)": )"[^"]*"', r'\1"<version>"', norm(page))
    doc["cli/report/report.html"] = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "<png>", page)
    doc["cli/report/report.html/png_sha256"] = [hashlib.sha256(m.encode()).hexdigest()
                                                for m in re.findall(r"data:image/png;base64,[A-Za-z0-9+/=]+", page)]  # fmt: skip
    t = pq.read_table(rep / "scores.parquet")
    _table("cli/report/scores.parquet", t, arrays, doc)
    doc["cli/report/scores.parquet/metadata"] = json.loads(norm(json.dumps(doc["cli/report/scores.parquet/metadata"])))
    run("plot", "plot", d / "plain.npy", "--out", d / "figs", "--top", 1, "--bins", 16, "--sigma", 0.5)
    doc["cli/plot/files"] = _without_added_figure(sorted(p.name for p in (d / "figs").iterdir()))
    doc["cli/plot/png_sha256"] = {p.name: hashlib.sha256(p.read_bytes()).hexdigest()
                                  for p in sorted((d / "figs").glob("*.png")) if p.stem != ADDED_FIGURE}  # fmt: skip

    out = d / "e.parquet"
    bad = {
        "nan-mode": ["score", d / "acts.npz", "--out", out, "--nan-mode", "nan"],
        "sigma nan": ["score", d / "acts.npz", "--out", out, "--sigma", "nan"],
        "sigma negative": ["score", d / "acts.npz", "--out", out, "--sigma", "-1"],
        "bins 1": ["score", d / "acts.npz", "--out", out, "--bins", "1"],
        "hd-bins 3": ["score", d / "acts.npz", "--out", out, "--hd-bins", "3"],
        "shuffles too many": ["score", d / "acts.npz", "--out", out, "--shuffles", "1e20"],
        "extent text": ["score", d / "acts.npz", "--out", out, "--extent", "1,2,3"],
        "extent reversed": ["score", d / "acts.npz", "--out", out, "--extent", "1,0,0,1"],
        "extent reversed, missing file": ["score", d / "missing.npz", "--out", out, "--extent", "1,0,0,1"],
        "missing file": ["score", d / "missing.npz", "--out", out],
        "bad file": ["score", d / "bad.npz", "--out", out],
        "out suffix": ["score", d / "acts.npz", "--out", d / "s.txt"],
        "out a directory": ["score", d / "acts.npz", "--out", d / "rep"],
        "out no folder": ["score", d / "acts.npz", "--out", d / "nodir" / "s.parquet"],
        "nan-mode before out": ["score", d / "missing.npz", "--out", d / "s.txt", "--nan-mode", "x"],
        "null missing": ["score", d / "acts.npz", "--out", out, "--null", d / "missing.npz"],
        "plot out is a file": ["plot", d / "acts.npz", "--out", d / "s.csv"],
        "report figure not png": ["report", d / "acts.npz", "--out", d / "rep2", "--figure", d / "s.csv"],
        "report figure missing": ["report", d / "acts.npz", "--out", d / "rep2", "--figure", d / "no.png"],
        "unknown option": ["score", d / "acts.npz", "--out", out, "--bogus", "1"],
        "unknown command": ["nosuch"],
        "missing out": ["score", d / "acts.npz"],
    }
    for name, args in bad.items():
        run("error " + name, *args)
    doc["cli/left behind"] = sorted(p.name for p in d.iterdir())
    return arrays, json.loads(norm(json.dumps(doc)))


def observe(tmp: Path):
    arrays, doc = observe_api()
    a2, d2 = observe_cli(tmp)
    arrays.update(a2)
    doc.update(d2)
    return arrays, doc


# ------------------------------------------------------------------------------------------ comparison
def _csv_without_added(csv: bytes) -> bytes:
    """The CSV without the ADDED_COLUMNS (no field holds a comma: numbers, and class names in quotes)."""
    lines = csv.split(b"\n")
    header = [f.strip(b'"').decode() for f in lines[0].split(b",")]
    assert all(c in header for c in ADDED_COLUMNS), header
    keep = [i for i, c in enumerate(header) if c not in ADDED_COLUMNS]
    return b"\n".join(b",".join(line.split(b",")[i] for i in keep) if line else line for line in lines)


def _help_without_added_option(text):
    """--help without the ADDED_OPTION's lines (its row of the options box, to its [default: ...] line)."""
    lines = text.split("\n")
    start = next(i for i, line in enumerate(lines) if re.match(rf"│ +{ADDED_OPTION} ", line))
    end = next(i for i in range(start, len(lines)) if "[default: " in lines[i])
    return "\n".join(lines[:start] + lines[end + 1 :])


def _without_added_figure(names):
    added = [f"{ADDED_FIGURE}.pdf", f"{ADDED_FIGURE}.png"]
    assert all(a in names for a in added), names
    return [n for n in names if n not in added]


def _report_without_additions(page, added_png):
    """report.html without the added figure, the added column of its table and source.key in its JSON."""
    lines = page.split("\n")
    figure = [i for i, line in enumerate(lines) if f"{ADDED_FIGURE}.pdf" in line]
    assert len(figure) == 1 and added_png in lines[figure[0]]
    del lines[figure[0]]
    header = next(line for line in lines if line.startswith("<h2>Scores</h2>"))
    col = re.findall(r"<th>(.*?)</th>", header).index(ADDED_REPORT_COLUMN)
    key = [i for i, line in enumerate(lines) if line.strip() == '&quot;key&quot;: &quot;activations&quot;,']
    assert len(key) == 1
    del lines[key[0]]
    out = []
    for line in lines:
        if line.startswith("<tr>") or line.startswith("<h2>Scores</h2>"):
            head, _, row = line.partition("<tr>")
            cells = re.findall(r"<t[hd]>.*?</t[hd]>", row)
            line = head + "<tr>" + "".join(c for i, c in enumerate(cells) if i != col) + "</tr>"
        out.append(line)
    return "\n".join(out)


def _take_out_additions(arrays, doc, problems):
    """Check that every table has the ADDED_COLUMNS, then remove them (in place) for the comparison."""
    for k in [k for k in doc if k.endswith("/columns")]:
        cols = doc[k]
        missing = [c for c in ADDED_COLUMNS if c not in cols]
        if missing:
            problems.append(f"{k}: added columns {missing} are not there")
        doc[k] = [c for c in cols if c not in ADDED_COLUMNS]
        prefix = k[: -len("/columns")]
        if not prefix.endswith(".csv"):
            for c in ADDED_COLUMNS:
                if arrays.pop(f"{prefix}/{c}", None) is None:
                    problems.append(f"{prefix}: no array for the added column {c}")


def _same(golden, new, where, problems, *, superset):
    """golden == new, NaN equal to NaN; with ``superset``, dicts in ``new`` may hold more keys."""
    if isinstance(golden, dict) and isinstance(new, dict):
        missing = [k for k in golden if k not in new]
        extra = [k for k in new if k not in golden]
        if missing or (extra and not superset):
            problems.append(f"{where}: keys missing {missing}, added {extra}")
        for k in golden:
            if k in new:
                _same(golden[k], new[k], f"{where}.{k}", problems, superset=superset)
    elif isinstance(golden, list) and isinstance(new, list):
        if len(golden) != len(new):
            problems.append(f"{where}: {len(golden)} items recorded, {len(new)} now")
        else:
            for i, (g, n) in enumerate(zip(golden, new, strict=True)):
                _same(g, n, f"{where}[{i}]", problems, superset=superset)
    elif isinstance(golden, float) and isinstance(new, float) and math.isnan(golden) and math.isnan(new):
        pass
    elif type(golden) is not type(new) or golden != new:
        problems.append(f"{where}: recorded {golden!r}, now {new!r}")


def _jsonify(doc):
    return json.loads(json.dumps(doc))  # what the golden file holds: tuples as lists, int keys as str


def record():
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        arrays, doc = observe(Path(tmp))
    _take_out_additions(arrays, doc, [])
    GOLDEN.mkdir(exist_ok=True)
    np.savez_compressed(GOLDEN / "arrays.npz", **arrays)
    (GOLDEN / "values.json").write_text(json.dumps(_jsonify(doc), indent=1, sort_keys=True) + "\n")
    print(f"recorded {len(arrays)} arrays and {len(doc)} values into {GOLDEN}")


@pytest.mark.slow
def test_scores_tables_files_and_messages_are_unchanged(tmp_path):
    arrays, doc = observe(tmp_path)
    problems: list[str] = []
    _take_out_additions(arrays, doc, problems)
    with np.load(GOLDEN / "arrays.npz", allow_pickle=False) as g:
        golden_arrays = {k: g[k] for k in g.files}
    if sorted(golden_arrays) != sorted(arrays):
        problems.append(f"arrays: missing {sorted(set(golden_arrays) - set(arrays))}, "
                        f"added {sorted(set(arrays) - set(golden_arrays))}")  # fmt: skip
    for k in sorted(set(golden_arrays) & set(arrays)):
        want, got = golden_arrays[k], np.asarray(arrays[k])
        if want.dtype != got.dtype or want.shape != got.shape:
            problems.append(f"{k}: recorded {want.dtype}{want.shape}, now {got.dtype}{got.shape}")
        elif not np.array_equal(want, got, equal_nan=want.dtype.kind in "fc"):
            bad = int((want != got).sum()) if want.dtype.kind not in "fc" else int(
                (~((want == got) | (np.isnan(want) & np.isnan(got)))).sum())
            problems.append(f"{k}: {bad} of {want.size} values differ")
    golden_doc = json.loads((GOLDEN / "values.json").read_text())
    new_doc = _jsonify(doc)
    if sorted(golden_doc) != sorted(new_doc):
        problems.append(f"values: missing {sorted(set(golden_doc) - set(new_doc))}, "
                        f"added {sorted(set(new_doc) - set(golden_doc))}")  # fmt: skip
    for k in sorted(set(golden_doc) & set(new_doc)):
        # Only the tables' metadata may gain keys; every other value is compared whole.
        _same(golden_doc[k], new_doc[k], k, problems, superset=k.endswith("/metadata"))
    assert not problems, "\n".join(problems[:60])


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit(__doc__)
    record()
