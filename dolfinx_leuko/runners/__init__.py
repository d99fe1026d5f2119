"""Scene kinds: each a short composition of problems, read top to bottom like the paper.

``RUNNERS`` maps a kind to the module that runs it (from the one list of kinds,
:data:`dolfinx_leuko.schema.KINDS`); a kind not listed is not available in this version and is
refused with a clear message.
"""

from __future__ import annotations

import importlib
from pathlib import Path

from dolfinx_leuko.scene import Scene, SceneError
from dolfinx_leuko.schema import KINDS

RUNNERS: dict[str, str] = {name: kind.runner for name, kind in KINDS.items()}


def describe(kind: str) -> str:
    """Which module runs a kind (for --dry-run)."""
    return RUNNERS.get(kind, "not available in this version")


def validate(scene: Scene) -> dict:
    """Check the kind's own tables (``--dry-run``); returns them resolved by table.

    In CGS, the defaults filled in, after the kind's own checks (drag: the outline is built).
    """
    if scene.kind not in RUNNERS:
        return {}
    module = importlib.import_module(RUNNERS[scene.kind])
    cfg = scene.resolved()
    if hasattr(module, "check"):
        module.check(scene, cfg)
    return cfg.tables()


def run(scene: Scene, out: Path, comm, resume: Path | None = None) -> dict:
    """Run a validated scene; returns its summary.

    ``resume``: a run folder with a checkpoint (the kinds that write them: adhesion).
    """
    if scene.kind not in RUNNERS:
        avail = ", ".join(RUNNERS) or "none"
        raise SceneError(
            f"scene kind '{scene.kind}' is not available in this version (available: {avail})"
        )
    module = importlib.import_module(RUNNERS[scene.kind])
    if resume is not None:
        if scene.kind != "adhesion":
            raise SceneError(f"--resume: scene kind '{scene.kind}' writes no checkpoints")
        return module.run(scene, Path(out), comm, resume=Path(resume))
    return module.run(scene, Path(out), comm)
