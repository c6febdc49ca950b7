"""Whether a dataset folder may be written to (it holds nothing but this dataset), and its saved config."""

from __future__ import annotations

from pathlib import Path

from trajgen.config import GenerationConfig, from_dict
from trajgen.dataset.atomic import json_text, write_text
from trajgen.dataset.checks import describe_path, manifest_problem, read_json
from trajgen.dataset.plan import CONFIG_FILE, FIX, RECEIPTS, plan_shards, read_receipt, receipt_path
from trajgen.errors import ConfigError, DatasetError

_TOP_LEVEL = {"manifest.json", "README.md", "arena.png", RECEIPTS, "train", "eval"}


def _saved_config(out: Path) -> tuple[GenerationConfig | None, str | None]:
    """The config in ``_shards/config.json`` (None if absent), or (None, why it is unusable)."""
    path = out / CONFIG_FILE
    try:
        return from_dict(GenerationConfig, read_json(path, "the saved generation config")), None
    except FileNotFoundError:
        return None, None
    except DatasetError as exc:
        return None, str(exc)
    except ConfigError as exc:
        return None, f"{path} is not a valid generation config ({exc})"


def check_folder(cfg: GenerationConfig, out: Path) -> list[str]:
    """Refuse an output folder that holds anything but (part of) this very dataset; return notes.

    Checked: the manifest's and the saved config's hashes, every shard receipt's hash, and that the split
    folders hold only shard files this config plans (hidden files, i.e. locks and temporary files of killed
    writers, are ignored). A malformed receipt or saved config is no evidence of another dataset: it is noted
    and remade. A corrupted manifest is refused, with the command that rebuilds it.
    """
    if out.exists() and not out.is_dir():
        raise DatasetError(f"--out {out} is a file; expected a folder for the dataset")
    if not out.exists():
        return []
    notes = []
    want = cfg.content_hash()
    other = f"{out} already holds another dataset"
    manifest, broken = manifest_problem(out)
    if manifest is not None and manifest["config_hash"] != want:
        raise DatasetError(f"{other} ({manifest['name']}, made with a different config); {FIX}")
    saved, saved_problem = _saved_config(out)
    if saved is not None and saved.content_hash() != want:
        raise DatasetError(f"{other} (its {CONFIG_FILE} differs from these options); {FIX}")
    strangers = sorted(p.name for p in out.iterdir() if p.name not in _TOP_LEVEL and not p.name.startswith("."))
    if strangers:
        raise DatasetError(f"{out} is not empty and is not a trajgen dataset (it holds {strangers[0]}); {FIX}")
    if (out / RECEIPTS).exists() and not (out / RECEIPTS).is_dir():
        raise DatasetError(f"{out / RECEIPTS}: expected the folder of the shard receipts, got a file; {FIX}")
    for split in ("train", "eval"):
        if (out / split).exists() and not (out / split).is_dir():
            raise DatasetError(f"{out / split}: expected the folder of the {split} shards, got a file; {FIX}")
    specs = plan_shards(cfg)
    by_receipt = {receipt_path(out, s).name: s for s in specs}
    receipts = {}
    if (out / RECEIPTS).is_dir():
        for rp in sorted((out / RECEIPTS).glob("*.json")):
            if rp.name == "config.json":
                continue
            if rp.name not in by_receipt:  # a receipt of a shard this config does not plan
                try:
                    foreign = read_json(rp, "a shard receipt")
                except DatasetError:
                    foreign = None
                if isinstance(foreign, dict) and foreign.get("config_hash") != want:
                    raise DatasetError(f"{other} (shard receipt {rp.name} has a different config); {FIX}")
                raise DatasetError(f"{other} (shard receipt {rp.name} is not one this config makes); {FIX}")
            try:
                receipt, problem = read_receipt(cfg, by_receipt[rp.name], out)
            except DatasetError:
                raise DatasetError(f"{other} (shard receipt {rp.name} has a different config); {FIX}") from None
            if problem:
                notes.append(problem)
            if receipt is not None:
                receipts[receipt["path"]] = receipt
    planned = {spec.path for spec in specs}
    for split in ("train", "eval"):
        if (out / split).is_dir():
            for f in sorted((out / split).iterdir()):
                if not f.name.startswith(".") and f"{split}/{f.name}" not in planned:
                    raise DatasetError(f"{other} (shard {split}/{f.name} is not one this config makes); {FIX}")
    if broken:
        if saved is not None and all(s.path in receipts and (out / s.path).is_file() for s in specs):
            raise DatasetError(f"{broken}; the shards and receipts are intact: rebuild it with `trajgen manifest {out}`")
        raise DatasetError(f"{broken}; delete it and rerun this command to finish the dataset")
    if saved_problem:
        notes.append(f"{saved_problem}; rewritten from these options")
    return notes


def save_config(cfg: GenerationConfig, out: Path) -> bool:
    """Write ``_shards/config.json`` (what ``trajgen manifest`` reads after cluster jobs); False if unchanged.

    An identical file is left alone, so that rerunning a finished dataset writes nothing (it may be read-only).
    """
    path = out / CONFIG_FILE
    text = json_text(cfg.to_dict())
    try:
        if path.read_bytes() == text.encode():
            return False
    except OSError:
        pass
    write_text(path, text)
    return True


def load_config(out: Path) -> GenerationConfig:
    """The generation config saved in ``DIR/_shards/config.json``."""
    out = Path(out)
    if not out.is_dir():
        raise DatasetError(f"expected a dataset folder, got {out} {describe_path(out)}")
    missing = DatasetError(f"{out} has no {CONFIG_FILE}: run `trajgen generate --out {out}` first")
    if not (out / CONFIG_FILE).exists():
        raise missing
    saved, problem = _saved_config(out)
    if problem:
        raise DatasetError(f"{problem}; rerun `trajgen generate --out {out}` with the dataset's options to rewrite it")
    if saved is None:  # removed since it was checked
        raise missing
    return saved
