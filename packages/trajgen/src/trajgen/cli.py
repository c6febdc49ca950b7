"""The ``trajgen`` command line: generate, validate, describe and card trajectory datasets."""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Annotated

import typer
from typer.exceptions import TyperException

from trajgen.config import GenerationConfig, from_dict, replace_path
from trajgen.errors import ConfigError, TrajgenError

app = typer.Typer(
    name="trajgen",
    help=(
        "Husky trajectory datasets: drive a Clearpath Husky (pybullet physics, or a kinematic unicycle) in a "
        "walled square with a wall-avoiding random policy, and write sharded, checksummed Parquet/HDF5 "
        "datasets with a 70/30 train/eval split, a manifest and a dataset card. The format is datasets/FORMAT.md."
    ),
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
)


def _parse_value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def build_config(
    config_file: Path | None,
    sets: list[str],
    **options,
) -> GenerationConfig:
    """The generation config: defaults, then ``--config FILE``, then the explicit options, then ``--set``."""
    data = {}
    if config_file is not None:
        try:
            data = json.loads(Path(config_file).read_text())
        except FileNotFoundError:
            raise ConfigError(f"--config: file {config_file} does not exist") from None
        except json.JSONDecodeError as exc:
            raise ConfigError(f"--config: {config_file} is not valid JSON ({exc})") from None
        if not isinstance(data, dict):
            raise ConfigError(f"--config: expected a JSON object, got {type(data).__name__}")
    cfg = from_dict(GenerationConfig, data)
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


def _progress(description: str):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    return Progress(
        TextColumn(description),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("trajectories"),
        TextColumn("{task.fields[rate]:>8.1f}/s"),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        transient=False,
        console=_stderr_console(),
    )


def _stderr_console():
    from rich.console import Console

    return Console(stderr=True)


@app.command()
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
    from trajgen.dataset.generate import check_folder, parse_shard_range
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
    )
    if workers < 1:
        raise ConfigError(f"--workers: expected a positive integer, got {workers}")
    parse_shard_range(shard_range, cfg.n_shards)  # fail before any output on a bad range
    check_folder(cfg, out)
    t0 = time.perf_counter()
    if quiet:
        result = run(cfg, out, workers=workers, shard_range=shard_range, name=name)
    else:
        with _progress(f"{cfg.env.backend} → {out}") as bar:
            task = bar.add_task("gen", total=None, rate=0.0)

            def on_progress(done, total):
                elapsed = time.perf_counter() - t0
                bar.update(task, completed=done, total=total, rate=done / elapsed if elapsed > 0 else 0.0)

            result = run(cfg, out, workers=workers, shard_range=shard_range, on_progress=on_progress, name=name)
    elapsed = time.perf_counter() - t0
    made = result["made"] * cfg.per_shard
    err = _stderr_console()
    err.print(
        f"made {result['made']} shard(s), kept {result['kept']} verified shard(s); "
        f"{made} trajectories in {elapsed:.1f} s ({made / elapsed if elapsed > 0 else 0:.1f}/s)",
        highlight=False,
    )
    if result["manifest"] is None:
        err.print(f"not all shards are finished yet; when they are, run: trajgen manifest {out}", highlight=False)
    else:
        print(out / "manifest.json")


@app.command()
def manifest(dataset: Annotated[Path, typer.Argument(help="Dataset folder whose shards are finished.")]) -> None:
    """Write manifest.json and the card from finished shards (after `generate --shard-range` jobs)."""
    from trajgen.dataset.generate import load_config
    from trajgen.dataset.manifest import finalize

    finalize(dataset, load_config(dataset))
    print(dataset / "manifest.json")


@app.command()
def validate(dataset: Annotated[Path, typer.Argument(help="Dataset folder.")]) -> None:
    """Recompute every shard's sha256 and check its schema; exit 1 and name every bad shard."""
    from trajgen.dataset.manifest import validate as check

    problems = check(dataset)
    if problems:
        for p in problems:
            print(f"BAD {p}", file=sys.stderr)
        print(f"trajgen: error: {len(problems)} bad shard(s) in {dataset}", file=sys.stderr)
        raise typer.Exit(1)
    m = json.loads((dataset / "manifest.json").read_text())
    print(f"OK {len(m['shards'])} shards verified in {dataset}")


@app.command()
def info(
    dataset: Annotated[Path, typer.Argument(help="Dataset folder.")],
    config: Annotated[bool, typer.Option("--config", help="Print the full generation config as JSON instead.")] = False,
) -> None:
    """Summarise a dataset: splits, counts, main settings, coverage, size on disk."""
    from trajgen.dataset.manifest import load_manifest

    m = load_manifest(dataset)
    if config:
        print(json.dumps(m["config"], indent=2))
        return
    env = m["config"]["env"]
    cov = m["coverage"]
    size = sum(s["bytes"] for s in m["shards"])
    lines = [
        f"dataset      {m['name']}  (version {m['dataset_version']}, schema {m['schema_version']}, created {m['created_utc']})",
        f"location     {dataset.resolve()}",
        f"backend      {m['backend']}   format {m['format']}   seed {m['seed']}",
        f"trajectories T = {m['T']} steps of dt = {m['dt']} s at {env['robot']['forward_speed_mps']} m/s "
        f"(path ≈ {m['T'] * m['dt'] * env['robot']['forward_speed_mps']:.1f} m)",
        f"arena        {m['arena']['side_m']} m square, x and y in [{m['arena']['xmin']}, {m['arena']['xmax']}] m",
        f"physics      step {env['physics']['timestep_s']:.4g} s, {env['physics']['solver_iterations']} solver iterations; "
        f"policy margin {env['policy']['margin_m']} m, look-ahead {env['policy']['lookahead_steps']} steps "
        "(all settings: trajgen info DIR --config)",
    ]
    for split, s in m["splits"].items():
        lines.append(f"split        {split:<5} {s['n_shards']:>4} shards {s['n_trajectories']:>9} trajectories")
    lines += [
        f"size         {size / 1e6:.2f} MB in {len(m['shards'])} shards",
        f"coverage     CV {cov['cv']:.3f} over {cov['bins']}x{cov['bins']} bins of ±{cov['reachable_half_width_m']:.2f} m; "
        f"min/mean {cov['min_over_mean']:.2f}, max/mean {cov['max_over_mean']:.2f}; "
        f"{100 * cov['fraction_near_wall']:.1f}% within {cov['near_wall_m']} m of a wall",
        f"fields       {', '.join(m['fields'])}",
        f"noise        odometry noise {'on' if env['noise']['enabled'] else 'off'}, "
        f"latency {env['noise']['latency_steps']} step(s)",
        "versions     " + ", ".join(f"{k} {v}" for k, v in m["versions"].items()),
    ]
    print("\n".join(lines))


@app.command()
def card(dataset: Annotated[Path, typer.Argument(help="Dataset folder.")]) -> None:
    """(Re)write the dataset card DIR/README.md from the manifest."""
    from trajgen.dataset.card import write_card
    from trajgen.dataset.manifest import load_manifest

    print(write_card(dataset, load_manifest(dataset)))


@app.command("config")
def show_config() -> None:
    """Print the default generation config as JSON (a starting point for --config FILE)."""
    print(json.dumps(GenerationConfig().to_dict(), indent=2))


def main() -> None:
    """Console-script entry point: errors become one line on stderr and a non-zero exit code."""
    try:
        rc = app(standalone_mode=False)  # returns the code of a typer.Exit raised by a command
        sys.exit(rc if isinstance(rc, int) else 0)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except TyperException as exc:  # usage errors: unknown option, bad value, missing argument
        print(f"trajgen: error: {exc.format_message()}", file=sys.stderr)
        sys.exit(exc.exit_code)
    except typer.Abort:
        print("trajgen: interrupted", file=sys.stderr)
        sys.exit(130)
    except TrajgenError as exc:
        print(f"trajgen: error: {exc}", file=sys.stderr)
        sys.exit(1)
    except OSError as exc:  # unwritable folder, full disk, a file where a folder should be
        print(f"trajgen: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), file=sys.stderr)
        sys.exit(1)
    except KeyboardInterrupt:
        print("trajgen: interrupted; rerun the same command to resume", file=sys.stderr)
        sys.exit(130)
