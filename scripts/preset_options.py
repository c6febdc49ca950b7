#!/usr/bin/env python
"""Print the Markdown table of every option each experiment preset sets (docs/slgcm.md, "What each preset sets").

The table is read from ``configs/experiment/*.yaml`` themselves, so it cannot drift from them: a test compares it
with the copy in docs/slgcm.md. Run ``python scripts/preset_options.py --write`` after changing a preset.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
PRESETS = ROOT / "configs" / "experiment"
DOC = ROOT / "docs" / "slgcm.md"
BEGIN, END = "<!-- preset-options:begin (scripts/preset_options.py) -->", "<!-- preset-options:end -->"
#: the order presets are listed in: the tests' preset first, then the recipes, then the references
ORDER = ("smoke", "fast", "hex", "fast_hd", "demo", "fast_gaussian", "banino", "paper")


def _flat(node: object, prefix: str = "") -> list[tuple[str, object]]:
    if isinstance(node, dict):
        out = []
        for k, v in node.items():
            out += _flat(v, f"{prefix}.{k}" if prefix else str(k))
        return out
    return [(prefix, node)]


def preset_options(path: Path) -> tuple[list[str], list[tuple[str, object]]]:
    """The presets a preset builds on, and the ``(option, value)`` pairs it sets (config groups as ``group=name``)."""
    raw = yaml.safe_load(path.read_text()) or {}
    bases, options = [], []
    for entry in raw.pop("defaults", []):
        if isinstance(entry, str):
            if entry != "_self_":
                bases.append(entry)
        else:
            for key, value in entry.items():
                options.append((key.removeprefix("override /") + " (group)", value))
    return bases, options + _flat(raw)


def _value(v: object) -> str:
    return "`null`" if v is None else f"`{str(v).lower() if isinstance(v, bool) else v}`"


def table() -> str:
    names = sorted((p.stem for p in PRESETS.glob("*.yaml")), key=lambda n: (ORDER.index(n) if n in ORDER else 99, n))
    lines = ["| preset | builds on | option | value |", "|---|---|---|---|"]
    for name in names:
        bases, options = preset_options(PRESETS / f"{name}.yaml")
        on = ", ".join(f"`{b}`" for b in bases) or "train.yaml"
        for i, (key, value) in enumerate(options):
            lines.append(f"| {f'`{name}`' if i == 0 else ''} | {on if i == 0 else ''} | `{key}` | {_value(value)} |")
    return "\n".join(lines) + "\n"


def documented() -> str:
    """The table as it stands in docs/slgcm.md, between its markers."""
    text = DOC.read_text()
    return text[text.index(BEGIN) + len(BEGIN):text.index(END)].strip("\n") + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="replace the table in docs/slgcm.md")
    if parser.parse_args().write:
        text = DOC.read_text()
        start, end = text.index(BEGIN) + len(BEGIN), text.index(END)
        DOC.write_text(text[:start] + "\n" + table() + text[end:])
    else:
        print(table(), end="")


if __name__ == "__main__":
    main()
