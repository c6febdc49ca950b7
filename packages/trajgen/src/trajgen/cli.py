"""The ``trajgen`` command line: generate, validate, describe and card trajectory datasets."""

from __future__ import annotations

import dataclasses
import errno
import json
import signal
import sys
import time
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from typer.exceptions import TyperException

from trajgen.config import GenerationConfig, from_dict, replace_path
from trajgen.errors import ConfigError, DatasetError, Interrupted, TrajgenError
from trajgen.importing.command import IMPORT_EPILOG_INVALID, IMPORT_HELP, make_import_command
from trajgen.progress import progress_bar, stderr_console

_INTERRUPTED = "130 / 143 interrupted by SIGINT / SIGTERM (rerun the same command to resume)"


def _exit_status(runtime: str, invalid: str, ok: str = "ok") -> str:
    """The ``--help`` epilog that documents a command's exit status."""
    return f"Exit status: 0 {ok}, 1 runtime failure ({runtime}), 2 invalid input ({invalid}), {_INTERRUPTED}."

app = typer.Typer(
    name="trajgen",
    help=(
        "Husky trajectory datasets: drive a Clearpath Husky (pybullet physics, or a kinematic unicycle) in a "
        "walled arena (a square, rectangle, circle or polygon, with inner walls and obstacles if asked) with a wall-avoiding random policy, and write sharded, checksummed Parquet/HDF5 "
        "datasets with a 70/30 train/eval split, a manifest and a dataset card. The format is datasets/FORMAT.md."
    ),
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


def _parse_value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def build_config(
    config_file: Path | None,
    sets: list[str],
    **options: Any,
) -> GenerationConfig:
    """The generation config: defaults, then ``--config FILE``, then the explicit options, then ``--set``."""
    data = {}
    if config_file is not None:
        from trajgen.dataset.checks import describe_path

        path = Path(config_file)
        if not path.is_file():
            raise ConfigError(f"--config: expected a JSON file, got {config_file} {describe_path(path)}")
        try:
            data = json.loads(path.read_bytes().decode("utf-8"))
        except OSError as exc:
            raise ConfigError(f"--config: cannot read {config_file} ({exc.strerror or exc})") from None
        except UnicodeDecodeError:
            raise ConfigError(f"--config: {config_file} is not valid JSON (not UTF-8 text)") from None
        except json.JSONDecodeError as exc:
            raise ConfigError(f"--config: {config_file} is not valid JSON ({exc})") from None
        if not isinstance(data, dict):
            raise ConfigError(f"--config: expected a JSON object, got {type(data).__name__}")
    cfg = from_dict(GenerationConfig, data)
    cfg = _with_arena(cfg, options.pop("arena_file", None), options.pop("arena", None), options.pop("arena_size", None))
    paths = {
        "format": "format",
        "shards": "n_shards",
        "per_shard": "per_shard",
        "train_fraction": "train_fraction",
        "seed": "seed",
        "dataset_version": "dataset_version",
        "backend": "env.backend",
        "steps": "env.n_steps",
        "dt": "env.dt_s",
        "speed": "env.robot.forward_speed_mps",
        "noise": "env.noise.enabled",
        "latency_steps": "env.noise.latency_steps",
        "physics_timestep": "env.physics.timestep_s",
        "start_region": "env.start_region",
    }
    for key, value in options.items():
        if value is not None:
            cfg = replace_path(cfg, paths[key], value)
    for item in sets:
        key, sep, value = item.partition("=")
        if not sep:
            raise ConfigError(f"--set: expected KEY=VALUE (e.g. env.policy.margin_m=0.6), got {item!r}")
        cfg = replace_path(cfg, key.strip(), _parse_value(value))
    # re-run validation of every section after the replacements
    return from_dict(GenerationConfig, dataclasses.asdict(cfg))


def read_arena_file(path: Path) -> dict:
    """The mapping of :class:`~trajgen.config.ArenaConfig` fields in the YAML or JSON file ``path``."""
    from trajgen.dataset.checks import describe_path

    if not Path(path).is_file():
        raise ConfigError(f"--arena-file: expected a YAML or JSON file, got {path} {describe_path(Path(path))}")
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except OSError as exc:
        raise ConfigError(f"--arena-file: cannot read {path} ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"--arena-file: {path} is not UTF-8 text") from None
    import yaml  # type: ignore[import-untyped]  # YAML is a superset of JSON, so one parser reads both

    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        at = f" at line {where.line + 1}" if where is not None else ""
        raise ConfigError(f"--arena-file: {path} is not valid YAML or JSON{at} ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"--arena-file: expected a mapping of arena fields (shape: ..., vertices: ...), got "
                          f"{type(data).__name__} in {path}")
    return data


def _with_arena(cfg: GenerationConfig, arena_file: Path | None, shape: str | None, size: str | None) -> GenerationConfig:
    """``cfg`` with the arena of ``--arena-file``, then ``--arena`` and ``--arena-size`` over it."""
    arena: dict[str, Any] = dataclasses.asdict(cfg.env.arena)
    if arena_file is not None:
        arena = read_arena_file(arena_file)
    if shape is not None:
        arena["shape"] = shape
    if size is not None:
        try:
            sides = [float(v) for v in size.lower().replace("×", "x").split("x")]
        except ValueError:
            sides = []
        kind = arena.get("shape", "square")
        if kind == "rectangle" and len(sides) == 2:
            arena["width_m"], arena["height_m"] = sides
        elif kind in ("square", "circle") and len(sides) == 1:
            arena["side_m"] = sides[0]
        else:
            wanted = {"rectangle": "WIDTHxHEIGHT in metres, e.g. 8x5.12", "square": "the side in metres, e.g. 9.6",
                      "circle": "the diameter in metres, e.g. 7.22"}.get(kind, "no size (a polygon's size is its vertices, "
                                                                        "in --arena-file)")
            raise ConfigError(f"--arena-size: expected {wanted} for a {kind}, got {size!r}")
    if arena_file is None and shape is None and size is None:
        return cfg
    return replace_path(cfg, "env.arena", arena)


@app.command(
    epilog=_exit_status(
        "the folder is locked by another writer, the disk is full, a worker process died, an I/O error",
        "a bad option or config value, an --out that holds something else, a malformed file in it",
    )
)
def generate(
    out: Annotated[Path, typer.Option("--out", "-o", help="Dataset folder to create (or resume).")],
    format: Annotated[str | None, typer.Option(help="Shard format: parquet or hdf5 [default: parquet].")] = None,
    shards: Annotated[int | None, typer.Option(help="Number of shards, train and eval together [default: 100].")] = None,
    train_fraction: Annotated[
        float | None, typer.Option(help="Fraction of the shards in the train split [default: 0.7].")
    ] = None,
    per_shard: Annotated[int | None, typer.Option(help="Trajectories per shard [default: 100].")] = None,
    seed: Annotated[int | None, typer.Option(help="Dataset seed; shard i uses SeedSequence(seed, spawn_key=(i,)) [default: 0].")] = None,
    backend: Annotated[
        str | None, typer.Option(help="physics (pybullet Husky) or kinematic (numpy unicycle) [default: physics].")
    ] = None,
    workers: Annotated[int, typer.Option(help="Parallel worker processes, one pybullet client each.")] = 1,
    shard_range: Annotated[
        str | None,
        typer.Option(help="Only make global shards A..B-1 (A:B), e.g. one cluster array task; then run `trajgen manifest`."),
    ] = None,
    steps: Annotated[int | None, typer.Option(help="Steps per trajectory T [default: 100].")] = None,
    dt: Annotated[float | None, typer.Option(help="Control period = dataset dt, seconds [default: 0.2].")] = None,
    speed: Annotated[float | None, typer.Option(help="Commanded forward speed, m/s [default: 0.5].")] = None,
    physics_timestep: Annotated[float | None, typer.Option(help="Physics step, seconds [default: 1/30].")] = None,
    noise: Annotated[
        bool | None, typer.Option("--noise/--no-noise", help="Record noisy odometry beside the ground truth.")
    ] = None,
    latency_steps: Annotated[int | None, typer.Option(help="Actuation latency in control periods [default: 0].")] = None,
    arena: Annotated[
        str | None,
        typer.Option(help="Arena shape: square, rectangle, circle (or polygon, from --arena-file) [default: square]."),
    ] = None,
    arena_size: Annotated[
        str | None,
        typer.Option(help="Arena size in metres: the side of a square, the diameter of a circle, WIDTHxHEIGHT of a "
                          "rectangle [default: 6.4]."),
    ] = None,
    arena_file: Annotated[
        Path | None,
        typer.Option(help="YAML or JSON file of arena fields: shape, side_m, width_m, height_m, vertices [[x, y], ...], "
                          "walls [{start, end, thickness_m}], obstacles [{kind: box|cylinder, centre, size_m, radius_m, "
                          "yaw_rad}] (datasets/FORMAT.md, docs/trajgen.md)."),
    ] = None,
    start_region: Annotated[
        str | None,
        typer.Option(help="Where trajectories start: centre (the central 2.1 m square) or free (anywhere the robot "
                          "fits) [default: centre]."),
    ] = None,
    dataset_version: Annotated[str | None, typer.Option(help="Version label of the dataset [default: 1.0.0].")] = None,
    name: Annotated[str | None, typer.Option(help="Dataset name [default: the folder name].")] = None,
    config: Annotated[
        Path | None, typer.Option("--config", help="JSON file with a (partial) generation config; see `trajgen config`.")
    ] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="Override any config key, e.g. --set env.policy.margin_m=0.6.")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Generate a dataset (or resume one: finished shards whose checksums verify are kept)."""
    from trajgen.dataset.generate import generate as run

    cfg = build_config(
        config,
        set_ or [],
        format=format,
        shards=shards,
        per_shard=per_shard,
        train_fraction=train_fraction,
        seed=seed,
        dataset_version=dataset_version,
        backend=backend,
        steps=steps,
        dt=dt,
        speed=speed,
        noise=noise,
        latency_steps=latency_steps,
        physics_timestep=physics_timestep,
        arena=arena,
        arena_size=arena_size,
        arena_file=arena_file,
        start_region=start_region,
    )
    if workers < 1:
        raise ConfigError(f"--workers: expected a positive integer, got {workers}")
    t0 = time.perf_counter()
    with progress_bar(f"{cfg.env.backend} → {out}", quiet=quiet) as on_progress:
        result = run(cfg, out, workers=workers, shard_range=shard_range, on_progress=on_progress, name=name)
    elapsed = time.perf_counter() - t0
    made = result["made"] * cfg.per_shard
    err = stderr_console()
    for note in result["notes"]:
        err.print(f"trajgen: note: {note}", highlight=False, soft_wrap=True)
    err.print(
        f"made {result['made']} shard(s), kept {result['kept']} verified shard(s); "
        f"{made} trajectories in {elapsed:.1f} s ({made / elapsed if elapsed > 0 else 0:.1f}/s)",
        highlight=False,
    )
    if result["manifest"] is None:
        err.print(f"not all shards are finished yet; when they are, run: trajgen manifest {out}", highlight=False)
    else:
        print(out / "manifest.json")


# registered here, after the helpers it takes, so that the command's module imports nothing of this one
app.command("import", help=IMPORT_HELP, epilog=_exit_status(
    "the folder is locked by another writer, the disk is full, an I/O error", IMPORT_EPILOG_INVALID,
))(make_import_command(read_arena_file=read_arena_file))


@app.command(
    epilog=_exit_status(
        "the folder is locked by another writer (e.g. a shard-range job still running), the disk is full",
        "not a dataset folder, shards missing or corrupted, a malformed _shards/config.json",
    )
)
def manifest(dataset: Annotated[Path, typer.Argument(help="Dataset folder whose shards are finished.")]) -> None:
    """Write manifest.json and the card from finished shards (after `generate --shard-range` jobs)."""
    from trajgen.dataset.folder import load_config
    from trajgen.dataset.lock import folder_lock, meta_lock
    from trajgen.dataset.manifest import finalize

    if (dataset / "_shards" / "import.json").is_file():
        raise DatasetError(f"{dataset} was made by `trajgen import`; rerun that same command to finish or rebuild its "
                           "manifest (verified shards are kept)")
    load_config(dataset)  # refuses a path that is not a dataset folder before a lock file is made in it
    with folder_lock(dataset), meta_lock(dataset):
        finalize(dataset, load_config(dataset))
    print(dataset / "manifest.json")


@app.command(
    epilog="Exit status: 0 every shard verified, 1 bad shard(s) found (each named on stderr) or an I/O error, "
    f"2 invalid input (not a dataset folder, a missing or malformed manifest.json), {_INTERRUPTED}."
)
def validate(dataset: Annotated[Path, typer.Argument(help="Dataset folder.")]) -> None:
    """Recompute every shard's sha256 and check its schema; exit 1 and name every bad shard."""
    from trajgen.dataset.manifest import load_manifest
    from trajgen.dataset.manifest import validate as check

    problems = check(dataset)
    if problems:
        for p in problems:
            print(f"BAD {p}", file=sys.stderr)
        print(f"trajgen: error: {len(problems)} bad shard(s) in {dataset}", file=sys.stderr)
        raise typer.Exit(1)
    print(f"OK {len(load_manifest(dataset)['shards'])} shards verified in {dataset}")


@app.command(epilog=_exit_status("an I/O error", "not a dataset folder, a missing or malformed manifest.json"))
def info(
    dataset: Annotated[Path, typer.Argument(help="Dataset folder.")],
    config: Annotated[bool, typer.Option("--config", help="Print the full generation config as JSON instead.")] = False,
) -> None:
    """Summarise a dataset: splits, counts, main settings, coverage, size on disk."""
    from trajgen.dataset.card import arena_text
    from trajgen.dataset.manifest import load_manifest

    m = load_manifest(dataset)
    if config:
        print(json.dumps(m["config"], indent=2))
        return
    env = m["config"]["env"]
    cov = m["coverage"]
    size = sum(s["bytes"] for s in m["shards"])
    if m["backend"] == "import":
        from trajgen.importing.command import info_lines

        print("\n".join(info_lines(dataset, m, size)))
        return
    lines = [
        f"dataset      {m['name']}  (version {m['dataset_version']}, schema {m['schema_version']}, created {m['created_utc']})",
        f"location     {dataset.resolve()}",
        f"backend      {m['backend']}   format {m['format']}   seed {m['seed']}",
        f"trajectories T = {m['T']} steps of dt = {m['dt']} s at {env['robot']['forward_speed_mps']} m/s "
        f"(path ≈ {m['T'] * m['dt'] * env['robot']['forward_speed_mps']:.1f} m)",
        f"arena        {arena_text(m)}, x in [{m['arena']['xmin']:g}, {m['arena']['xmax']:g}] m, "
        f"y in [{m['arena']['ymin']:g}, {m['arena']['ymax']:g}] m",
        f"physics      step {env['physics']['timestep_s']:.4g} s, {env['physics']['solver_iterations']} solver iterations; "
        f"policy margin {env['policy']['margin_m']} m, look-ahead {env['policy']['lookahead_steps']} steps "
        "(all settings: trajgen info DIR --config)",
    ]
    for split, s in m["splits"].items():
        lines.append(f"split        {split:<5} {s['n_shards']:>4} shards {s['n_trajectories']:>9} trajectories")
    lines += [
        f"size         {size / 1e6:.2f} MB in {len(m['shards'])} shards",
        f"coverage     CV {cov['cv']:.3f} over the {cov.get('free_bins', cov['bins'] ** 2)} free bins of a "
        f"{cov['bins']}x{cov['bins']} grid of the reachable region; "
        f"min/mean {cov['min_over_mean']:.2f}, max/mean {cov['max_over_mean']:.2f}; "
        f"{100 * cov['fraction_near_wall']:.1f}% within {cov['near_wall_m']} m of a wall",
        f"fields       {', '.join(m['fields'])}",
        f"noise        odometry noise {'on' if env['noise']['enabled'] else 'off'}, "
        f"latency {env['noise']['latency_steps']} step(s)",
        "versions     " + ", ".join(f"{k} {v}" for k, v in m["versions"].items()),
    ]
    print("\n".join(lines))


@app.command(
    epilog=_exit_status(
        "the folder is locked by another writer, the disk is full", "not a dataset folder, a malformed manifest.json"
    )
)
def card(dataset: Annotated[Path, typer.Argument(help="Dataset folder.")]) -> None:
    """(Re)write the dataset card DIR/README.md from the manifest."""
    from trajgen.dataset.card import write_card
    from trajgen.dataset.lock import folder_lock, meta_lock
    from trajgen.dataset.manifest import load_manifest

    load_manifest(dataset)  # refuses a path that is not a dataset folder before locking it
    with folder_lock(dataset), meta_lock(dataset):
        m = load_manifest(dataset)
        if m["backend"] == "import":
            from trajgen.importing.card import rewrite_import_card

            print(rewrite_import_card(dataset, m))
        else:
            print(write_card(dataset, m))


@app.command("config", epilog="Exit status: 0 ok.")
def show_config() -> None:
    """Print the default generation config as JSON (a starting point for --config FILE)."""
    print(json.dumps(GenerationConfig().to_dict(), indent=2))


def _raise_interrupted(signum: int, frame: object) -> NoReturn:
    raise Interrupted(signum)


def _os_error_line(exc: OSError) -> tuple[str, int]:
    """One line and an exit status for an OSError no trajgen code turned into its own error."""
    name = exc.filename or ""
    if exc.errno in (errno.ENOSPC, errno.EDQUOT):
        from trajgen.dataset.atomic import no_space

        return str(no_space(Path(name or "."), exc)), 1
    if isinstance(exc, IsADirectoryError):
        return f"expected a file, got {name} which is a folder", 2
    if isinstance(exc, NotADirectoryError):
        return f"expected a folder, got {name}, a path through a file", 2
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return f"cannot write {name}: {exc.strerror}; make its folder writable or choose another --out", 1
    return f"{exc.strerror or exc}: {name}".rstrip(": "), 1


def main() -> None:
    """Console-script entry point: errors become one line on stderr and the exit status of their kind.

    0 ok, 1 runtime failure (:class:`~trajgen.errors.RuntimeFailure`, an I/O error), 2 invalid input (a usage
    error, :class:`~trajgen.errors.InputError`), 128 + N after signal N (SIGINT 130, SIGTERM 143).
    """
    # SIGTERM as an exception, like SIGINT: every finally on the way (temporary files, worker processes) runs
    signal.signal(signal.SIGTERM, _raise_interrupted)
    signal.signal(signal.SIGINT, _raise_interrupted)
    try:
        rc = app(standalone_mode=False)  # returns the code of a typer.Exit raised by a command
        sys.exit(rc if isinstance(rc, int) else 0)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except TyperException as exc:  # usage errors: unknown option, bad value, missing argument (exit 2)
        print(f"trajgen: error: {exc.format_message()}", file=sys.stderr)
        sys.exit(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        print("trajgen: interrupted; rerun the same command to resume", file=sys.stderr)
        sys.exit(130)
    except Interrupted as exc:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second signal must not interrupt the exit
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        print("trajgen: interrupted; rerun the same command to resume", file=sys.stderr)
        sys.exit(exc.exit_code)
    except TrajgenError as exc:
        print(f"trajgen: error: {exc}", file=sys.stderr)
        sys.exit(exc.exit_code)
    except OSError as exc:  # unwritable folder, I/O error
        line, code = _os_error_line(exc)
        print(f"trajgen: error: {line}", file=sys.stderr)
        sys.exit(code)
