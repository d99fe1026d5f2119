"""What every benchmark shares: its command line, its Markdown table and its JSON file.

- :func:`parser` gives ``--out`` (the folder of the table), ``--json`` (a copy of the
  results elsewhere) and ``--set key=value`` (repeatable). A benchmark that runs scenes
  says so (``scene=True``) and applies the ``--set`` items to every scene it runs, after
  its own changes (:func:`scene_data`); one that runs no scene rejects ``--set`` with a
  one-line error and exit status 2 (:func:`parse`).
- :func:`table` builds a Markdown table from rows (dicts) and columns (header, cell);
  :func:`write_markdown` writes it (rank 0) and prints it, :func:`write_json` writes JSON.

``./leuko bench NAME`` runs ``benchmarks/NAME.py`` (files starting with ``_`` are not
benchmarks).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

DASH = "—"


def _rank() -> int:
    if "mpi4py.MPI" not in sys.modules:
        return 0
    from mpi4py import MPI

    return MPI.COMM_WORLD.rank


def error(name: str, message: str) -> None:
    """A usage error: one line ``leuko: error: bench NAME: ...`` (rank 0), exit status 2."""
    if _rank() == 0:
        print(f"leuko: error: bench {name}: {message}", file=sys.stderr, flush=True)
    raise SystemExit(2)


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line, from rank 0, and exit status 2."""

    def error(self, message: str):  # noqa: D102 (argparse's)
        error(self.prog, message)


def parser(doc: str, name: str, *, scene: bool, out: str | None = None,
           json_file: bool = True) -> argparse.ArgumentParser:
    """The argument parser of benchmark ``name`` (its ``--help`` is the module docstring).

    ``scene``: whether the benchmark runs scenes (then ``--set`` changes them; otherwise
    ``--set`` is refused). ``out``: the default folder (``results/bench-NAME``).
    """
    ap = _Parser(prog=name, description=doc.splitlines()[0],
                 epilog="\n".join(doc.splitlines()[1:]).strip() or None,
                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=out or f"results/bench-{name}",
                    help="folder of the table, plots and results (default: %(default)s)")
    if json_file:
        ap.add_argument("--json", metavar="FILE", help="also write the results as JSON here")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help=("a scene value, applied to every scene this benchmark runs (after "
                          "its own changes); repeatable" if scene else
                          "not taken: this benchmark runs no scene"))
    ap.set_defaults(_takes_set=scene)
    return ap


def parse(ap: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse the command line; refuse ``--set`` for a benchmark that runs no scene."""
    args = ap.parse_args(argv)
    if args.set and not args._takes_set:
        error(ap.prog, f"does not take --set (it runs no scene; got --set {args.set[0]})")
    if args.set:
        for item in args.set:
            if "=" not in item:
                error(ap.prog, f"--set {item!r}: expected dotted.key=value")
    return args


def scene_data(data: dict[str, Any], sets: Sequence[str]) -> dict[str, Any]:
    """A scene dictionary with the ``--set`` items laid over it (a copy)."""
    from dolfinx_leuko.scene import apply_overrides

    return apply_overrides(data, list(sets))


def set_keys(sets: Sequence[str]) -> dict[str, str]:
    """The ``--set`` items by dotted key (for error messages that name them)."""
    return {s.split("=", 1)[0].strip(): s for s in sets if "=" in s}


def load(name: str, data: dict[str, Any], source: str, sets: Sequence[str]):
    """Validate a scene dictionary with the ``--set`` items laid over it.

    A scene that does not validate is a usage error of benchmark ``name`` (one line, exit
    status 2), as in ``./leuko run``.
    """
    from dolfinx_leuko.scene import SceneError, load_scene_data

    try:
        return load_scene_data(scene_data(data, sets), source, sets=set_keys(sets))
    except SceneError as e:
        error(name, str(e))


def fmt(value: Any, spec: str = "") -> str:
    """``value`` formatted by ``spec``; a dash for None."""
    return DASH if value is None else format(value, spec)


Cell = str | tuple[str, str] | Callable[[dict], str]


def _cell(row: dict, cell: Cell) -> str:
    if callable(cell):
        return cell(row)
    if isinstance(cell, tuple):
        return fmt(row.get(cell[0]), cell[1])
    return str(row.get(cell, DASH))


def table(columns: Sequence[tuple[str, Cell]], rows: Iterable[dict]) -> list[str]:
    """The lines of a Markdown table.

    ``columns``: (header, cell) pairs; a cell is a key (its value as text, a dash when
    missing), a (key, format spec) pair (a dash for None) or a function of the row.
    """
    lines = ["| " + " | ".join(h for h, _ in columns) + " |", "|---" * len(columns) + "|"]
    for r in rows:
        lines.append("| " + " | ".join(_cell(r, c) for _, c in columns) + " |")
    return lines


def write_markdown(path: Path, lines: Sequence[str], echo: bool = True) -> str:
    """Write the lines (rank 0 only; the folder is made) and print them; returns the text."""
    text = "\n".join(lines) + "\n"
    if _rank() == 0:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        if echo:
            print(text, end="", flush=True)
    return text


def write_json(path: Path | str | None, doc: Any) -> None:
    """Write ``doc`` as JSON (rank 0; nothing for ``path=None``); non-JSON values as text."""
    if path is None or _rank() != 0:
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc, indent=2, default=str) + "\n")
