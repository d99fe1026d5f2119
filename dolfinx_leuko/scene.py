"""Scene files: one TOML file says which physics are on, the parameters, resolution and outputs.

A scene is read, overridden with ``--set dotted.key=value``, validated (pydantic for the
structure, :mod:`dolfinx_leuko.params` for the physical parameters) and handed to the scene
kind that runs it (:mod:`dolfinx_leuko.scenes`).
"""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from dolfinx_leuko.params import ParameterError, Parameters, make_parameters

KINDS = ("drag", "equilibrium", "adhesion", "peel")
DEFAULT_SCENE = Path(__file__).parent / "scenes" / "default.toml"


class SceneError(ValueError):
    """A scene file that cannot be read or does not validate."""


class Scene(BaseModel):
    """The structure of a scene file; the tables beyond ``parameters`` belong to the kind.

    ``[parameters]`` (DESIGN.md §3), ``[shape]`` (the cell's shape), ``[mesh]`` (resolution:
    ``level`` ...), ``[load]`` (prescribed loads), ``[solver]``, ``[time]``, ``[output]``,
    ``[model]`` (the modelling closures: the paper's or this code's, see docs/model.md).
    """

    model_config = ConfigDict(extra="forbid")

    kind: Literal["drag", "equilibrium", "adhesion", "peel"]
    name: str = ""
    description: str = ""
    parameters: dict[str, float | int | str] = Field(default_factory=dict)
    shape: dict[str, Any] = Field(default_factory=dict)
    mesh: dict[str, Any] = Field(default_factory=dict)
    load: dict[str, Any] = Field(default_factory=dict)
    solver: dict[str, Any] = Field(default_factory=dict)
    time: dict[str, Any] = Field(default_factory=dict)
    output: dict[str, Any] = Field(default_factory=dict)
    model: dict[str, Any] = Field(default_factory=dict)
    source: str = ""

    def physical(self) -> Parameters:
        """The validated physical parameters in CGS."""
        return make_parameters(self.parameters)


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


def describe_error(e: Exception, source: str = "") -> str:
    """One line for a validation error (pydantic's are several lines)."""
    if isinstance(e, ValidationError):
        msg = "; ".join(f"{'.'.join(map(str, err['loc']))}: {err['msg']}" for err in e.errors())
    else:
        msg = str(e)
    return f"{source}: {msg}" if source else msg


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
        SceneError: with a message that names the file, the key and the problem.
    """
    path = Path(path) if path is not None else DEFAULT_SCENE
    data = apply_overrides(read_toml(path, "scene"), overrides or [])
    data.setdefault("name", path.stem)
    return load_scene_data(data, str(path))


def load_scene_data(data: dict[str, Any], source: str) -> Scene:
    """Validate a scene dictionary (read from ``source``)."""
    data = dict(data)
    data["source"] = source
    path = source
    try:
        scene = Scene.model_validate(data)
    except ValidationError as e:
        msgs = "; ".join(
            f"{'.'.join(map(str, err['loc']))}: {err['msg']}" for err in e.errors()
        )
        raise SceneError(f"{path}: {msgs}") from None
    try:
        scene.physical()
    except ParameterError as e:
        raise SceneError(f"{path}: {e}") from None
    return scene
