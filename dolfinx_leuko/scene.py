"""Scene files: one TOML file says which physics are on, the parameters, resolution and outputs.

A scene is read, overridden with ``--set dotted.key=value``, validated (pydantic for the
structure, :mod:`dolfinx_leuko.params` for the physical parameters, :mod:`dolfinx_leuko.schema`
for the kind's tables: :meth:`Scene.resolved`) and handed to the scene kind that runs it
(:mod:`dolfinx_leuko.runners`).
"""

from __future__ import annotations

import copy
import difflib
import tomllib
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from dolfinx_leuko.params import ParameterError, Parameters, make_parameters, to_cgs
from dolfinx_leuko.schema import KIND_NAMES

KINDS = KIND_NAMES  # the scene kinds (dolfinx_leuko.schema.KINDS)
DEFAULT_SCENE = Path(__file__).parent / "runners" / "default.toml"


class SceneError(ValueError):
    """A scene file that cannot be read or does not validate."""


class Scene(BaseModel):
    """The structure of a scene file; the tables beyond ``parameters`` belong to the kind.

    ``[parameters]`` (docs/model.md §1), ``[shape]`` (the cell's shape), ``[mesh]`` (resolution:
    ``level`` ...), ``[load]`` (prescribed loads), ``[wall]`` (the ligands on the wall),
    ``[solver]``, ``[time]``, ``[output]``, ``[model]`` (the modelling closures: the paper's or
    this code's, see docs/model.md).
    """

    model_config = ConfigDict(extra="forbid")

    kind: Literal[KINDS]
    name: str = ""
    description: str = ""
    parameters: dict[str, float | int | str] = Field(default_factory=dict)
    shape: dict[str, Any] = Field(default_factory=dict)
    mesh: dict[str, Any] = Field(default_factory=dict)
    load: dict[str, Any] = Field(default_factory=dict)
    wall: dict[str, Any] = Field(default_factory=dict)
    solver: dict[str, Any] = Field(default_factory=dict)
    time: dict[str, Any] = Field(default_factory=dict)
    output: dict[str, Any] = Field(default_factory=dict)
    model: dict[str, Any] = Field(default_factory=dict)
    source: str = ""

    def physical(self) -> Parameters:
        """The validated physical parameters in CGS."""
        return make_parameters(self.parameters)

    def resolved(self):
        """The kind's tables checked and resolved, in CGS.

        See :func:`dolfinx_leuko.schema.resolve` (SceneError naming the key).
        """
        from dolfinx_leuko.schema import resolve

        return resolve(self)


def to_toml(data: dict[str, Any]) -> str:
    """A scene dictionary as TOML (scalars and lists first, then one table per dict)."""

    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, int | float):
            return repr(float(v)) if isinstance(v, float) else str(v)
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, list | tuple):
            return "[" + ", ".join(val(x) for x in v) + "]"
        if v is None:
            return '""'
        raise TypeError(f"cannot write {type(v).__name__} to TOML")

    lines, tables = [], []
    for k, v in data.items():
        (tables if isinstance(v, dict) else lines).append((k, v))
    out = [f"{k} = {val(v)}" for k, v in lines]
    for k, v in tables:
        out += ["", f"[{k}]"] + [f"{kk} = {val(vv)}" for kk, vv in v.items()
                                if not isinstance(vv, dict)]
    return "\n".join(out) + "\n"


# What load_scene_data learnt about each scene source (the file, or a name such as "fit"):
# its kind, which table holds which key, and which dotted keys came from ``--set`` (with the
# text the user typed). describe_error reads it, so that the errors of the kinds' tables
# (validated later, in dolfinx_leuko/schema.py) name the table and where the value came from.
_ORIGINS: dict[str, dict[str, Any]] = {}


def _register(data: dict[str, Any], source: str, sets: dict[str, str] | None) -> dict:
    rec = {"kind": data.get("kind"),
           "tables": {k: dict(v) for k, v in data.items() if isinstance(v, dict)},
           "sets": dict(sets or {})}
    _ORIGINS[source] = rec
    return rec


def _where(rec: dict, dotted: str, source: str) -> str:
    """Where ``dotted`` came from: ``--set ITEM`` if given on the command line, else the file.

    ``--set ITEM`` also when the user gave its table (or a key inside ``dotted``).
    """
    sets = rec.get("sets", {})
    parts = dotted.split(".")
    for n in range(len(parts), 0, -1):
        item = sets.get(".".join(parts[:n]))
        if item is not None:
            return f"--set {item}"
    inside = [v for k, v in sets.items() if k.startswith(dotted + ".")]
    return f"--set {inside[0]}" if inside else source


def origin(source: str, dotted: str) -> str:
    """Where the value of ``dotted`` (``mesh.h_cut``) of a scene came from.

    ``--set ITEM`` if the user gave it on the command line, else the file ``source`` ("" if
    the scene has no source).
    """
    rec = _ORIGINS.get(source, {})
    return _where(rec, dotted, source) if (rec or source) else ""


def _model_named(title: str):
    """The pydantic model class called ``title`` (for its list of allowed keys), or None."""
    todo, found = list(BaseModel.__subclasses__()), None
    while todo:
        cls = todo.pop()
        ours = cls.__module__.startswith("dolfinx_leuko")
        if cls.__name__ == title and (found is None or ours):
            found = cls
        todo += cls.__subclasses__()
    return found


def _hint(word: str, choices, fmt: str = "'{}'") -> str:
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f"; did you mean {fmt.format(close[0])}?" if close else ""


def _choices(model, field: str) -> tuple:
    """The values a Literal field allows (empty if the field is not a Literal)."""
    info = getattr(model, "model_fields", {}).get(field)
    if info is None:
        return ()
    ann = info.annotation
    return get_args(ann) if get_origin(ann) is Literal else ()


def _scene_tables() -> list[str]:
    return [k for k, f in Scene.model_fields.items() if get_origin(f.annotation) is dict]


def _scene_scalars() -> list[str]:
    return [k for k in Scene.model_fields if k not in _scene_tables() and k != "source"]


def describe_error(e: Exception, source: str = "") -> str:
    """One line for a validation error (pydantic's are several lines).

    For a pydantic error of a scene or of a kind's tables: each key once, named with its
    table (``mesh.level``), its value and what is allowed; an unknown key or table with the
    allowed ones and the closest match; prefixed by the file, or by ``--set ITEM`` when the
    user gave the value on the command line.
    """
    if not isinstance(e, ValidationError):
        msg = str(e)
        return f"{source}: {msg}" if source else msg
    rec = _ORIGINS.get(source, {})
    model = _model_named(e.title)
    is_scene = model is Scene
    groups: dict[tuple, list[dict]] = {}
    for err in e.errors():
        loc = tuple(str(x) for x in err["loc"])
        # the key itself; union members add their type to the location (level.int, ...)
        n = 2 if is_scene and len(loc) > 1 and loc[0] in _scene_tables() else 1
        groups.setdefault(loc[:n], []).append(err)
    by_where: dict[str, list[str]] = {}
    for loc, errs in groups.items():
        where, text = _describe_one(loc, errs, rec, model, is_scene, source)
        by_where.setdefault(where, []).append(text)
    return "; ".join(f"{w}: {'; '.join(t)}" if w else "; ".join(t)
                     for w, t in by_where.items())


def _describe_one(loc: tuple, errs: list[dict], rec: dict, model, is_scene: bool,
                  source: str) -> tuple[str, str]:
    """(where the value came from, what is wrong with it) for one key."""
    err = errs[0]
    key = loc[-1] if loc else ""
    if is_scene:
        dotted = ".".join(loc)
        table = loc[0] if len(loc) > 1 else None
    else:
        # a kind's tables are validated merged: find the table the key was written in
        holders = [t for t, keys in rec.get("tables", {}).items() if key in keys]
        table = holders[0] if holders else None
        dotted = f"{table}.{key}" if table else key
    where = _where(rec, dotted, source) if (rec or source) else ""
    kind = rec.get("kind")
    if err["type"] == "extra_forbidden":
        tables = _scene_tables()
        if is_scene and isinstance(err.get("input"), dict):
            return where, (f"unknown table [{key}] (allowed: "
                           f"{', '.join(f'[{t}]' for t in tables)})"
                           + _hint(key, tables, "[{}]"))
        if is_scene:
            return where, (f"unknown key '{key}' (allowed at the top of a scene: "
                           f"{', '.join(_scene_scalars())}; and the tables "
                           f"{', '.join(f'[{t}]' for t in tables)})"
                           + _hint(key, _scene_scalars() + tables))
        allowed = list(getattr(model, "model_fields", {}))
        scope = f"[{table}]" if table else "this scene"
        of = (f"{'an' if kind[:1] in 'aeiou' else 'a'} {kind} scene"
              if isinstance(kind, str) and kind else "this scene")
        listed = f" (allowed in the tables of {of}: {', '.join(allowed)})" if allowed else ""
        return where, f"unknown key '{key}' in {scope}{listed}" + _hint(key, allowed)
    text = " or ".join(dict.fromkeys(_lower(x["msg"]) for x in errs))
    value = err.get("input")
    choices = _choices(model, key) if not is_scene or len(loc) == 1 else ()
    if err["type"] == "missing":
        allowed = f" (one of {', '.join(map(repr, choices))})" if choices else ""
        return where, f"{dotted} is missing{allowed}"
    hint = _hint(value, choices) if choices and isinstance(value, str) else ""
    if where.startswith("--set "):
        return where, f"{text}{hint}"
    return where, f"{dotted} = {value!r}: {text}{hint}"


def _lower(msg: str) -> str:
    return msg[:1].lower() + msg[1:]


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML literal if it reads as one (1e-9, true, [3, 6]), else a string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``dotted.key=value`` overrides to a scene dictionary (returns a copy)."""
    data = copy.deepcopy(data)
    for item in overrides:
        if "=" not in item:
            raise SceneError(f"--set {item!r}: expected dotted.key=value")
        key, text = item.split("=", 1)
        parts = key.strip().split(".")
        node = data
        for p in parts[:-1]:
            node = node.setdefault(p, {})
            if not isinstance(node, dict):
                raise SceneError(f"--set {item!r}: {p!r} is not a table")
        node[parts[-1]] = parse_value(text.strip())
    return data


def read_toml(path: Path, what: str = "scene") -> dict[str, Any]:
    """A TOML file as a dictionary; SceneError naming the file if missing or malformed."""
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise SceneError(f"{what} file not found: {path}") from None
    except tomllib.TOMLDecodeError as e:
        raise SceneError(f"{path}: not valid TOML: {e}") from None


def merge_tables(base: dict[str, Any], change: dict[str, Any]) -> dict[str, Any]:
    """A scene dictionary with ``change`` laid over ``base`` table by table (a copy)."""
    out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    for k, v in change.items():
        out[k] = {**out.get(k, {}), **v} if isinstance(v, dict) else v
    return out


def load_scene(path: str | Path | None = None, overrides: list[str] | None = None) -> Scene:
    """Read, override and validate a scene; ``None`` means the default scene.

    Raises:
        SceneError: with a message that names the file (or the ``--set`` item the value
            came from), the key and the problem.
    """
    path = Path(path) if path is not None else DEFAULT_SCENE
    data = apply_overrides(read_toml(path, "scene"), overrides or [])
    data.setdefault("name", path.stem)
    sets = {item.split("=", 1)[0].strip(): item for item in overrides or [] if "=" in item}
    return load_scene_data(data, str(path), sets=sets)


def load_scene_data(data: dict[str, Any], source: str,
                    sets: dict[str, str] | None = None) -> Scene:
    """Validate a scene dictionary (read from ``source``).

    ``sets``: the dotted keys given with ``--set``, each with the text the user typed; an
    error in one of them names ``--set ...`` rather than the file.
    """
    data = dict(data)
    data["source"] = source
    rec = _register(data, source, sets)
    try:
        scene = Scene.model_validate(data)
    except ValidationError as e:
        raise SceneError(describe_error(e, source)) from None
    for key, value in scene.parameters.items():
        try:
            to_cgs(key, value)
        except ParameterError as e:
            raise SceneError(f"{_where(rec, f'parameters.{key}', source)}: {e}") from None
    try:
        scene.physical()
    except ParameterError as e:
        # a cross-check of several parameters: the file and every --set of a parameter
        given = [f"--set {v}" for k, v in rec["sets"].items() if k.startswith("parameters")]
        raise SceneError(f"{' with '.join([source, *given])}: {e}") from None
    return scene
