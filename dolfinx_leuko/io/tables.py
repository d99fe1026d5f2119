"""Summary JSON and CSV tables, written by rank 0 of the communicator; fields as VTX time
series (:func:`write_vtx_step`, :func:`read_vtx`)."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import numpy as np

import dolfinx_leuko


def provenance() -> dict:
    """Code version and git commit (for traceability of every number)."""
    repo = Path(__file__).resolve().parents[2]
    try:
        commit = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"],
                                capture_output=True, text=True, timeout=10).stdout.strip()
        dirty = bool(subprocess.run(["git", "-C", str(repo), "status", "--porcelain",
                                     "--untracked-files=no"], capture_output=True, text=True,
                                    timeout=10).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "", False
    return {"version": dolfinx_leuko.__version__, "commit": commit, "dirty": dirty}


def _clean(v):
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_clean(x) for x in v]
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def write_json(path: Path, data: dict, comm) -> None:
    """Write ``data`` as JSON (rank 0), creating the folder."""
    if comm.rank == 0:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(_clean(data), indent=2) + "\n")


def write_csv(path: Path, columns: dict[str, np.ndarray], comm, header: str = "",
              meta: dict | None = None) -> None:
    """Write equal-length columns as CSV (rank 0): one line of column names, then the rows,
    so that any CSV reader (``pandas.read_csv(path)``) reads it without options.

    ``header`` (a description) and ``meta`` (more entries, e.g. the time) go to the JSON
    sidecar ``<name>.csv.json`` with the file's name and its columns.
    """
    if comm.rank != 0:
        return
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    data = np.column_stack([np.asarray(columns[k], dtype=float) for k in names])
    with path.open("w") as f:
        f.write(",".join(names) + "\n")
        np.savetxt(f, data, delimiter=",", fmt="%.10g")
    side = path.with_name(path.name + ".json")
    if header or meta:
        info = {"file": path.name, "columns": names}
        if header:
            info["description"] = " ".join(line.strip() for line in header.splitlines())
        info.update(meta or {})
        side.write_text(json.dumps(_clean(info), indent=2) + "\n")
    elif side.exists():
        side.unlink()


def write_resolved(out: Path, scene, tables: dict, comm) -> None:
    """The scene as resolved (defaults filled in, parameters in CGS) as ``scene.toml``."""
    from dolfinx_leuko.scene import to_toml

    data = scene.model_dump()
    data.update({k: {kk: vv for kk, vv in v.items() if vv is not None}
                 for k, v in tables.items()})
    data["parameters"] = dict(scene.physical().values)
    if comm.rank == 0:
        out.mkdir(parents=True, exist_ok=True)
        (out / "scene.toml").write_text(
            "# the scene as resolved by dolfinx_leuko (defaults filled in; CGS units)\n"
            + to_toml(data))


# -- fields: VTX time series ----------------------------------------------------------------
VTX_ENGINE = "BP5"  # appending after a given step (a resumed run) needs BP5


def _adios2():
    """The ADIOS2 Python bindings, the MPI build (the library DOLFINx writes with) if it can
    still be chosen: Debian's ``adios2`` loads its serial build in a process not started by
    mpirun unless ``ADIOS2_ALWAYS_USE_MPI`` is set."""
    import os
    import sys

    if "adios2" not in sys.modules:
        os.environ.setdefault("ADIOS2_ALWAYS_USE_MPI", "1")
    import adios2

    return adios2.bindings


def _open(b, comm, path: Path, mode, io_name: str, params: dict | None = None):
    adios = b.ADIOS(comm) if b.is_built_with_mpi else b.ADIOS()
    if not b.is_built_with_mpi and comm.size > 1:
        raise RuntimeError("the ADIOS2 Python bindings in use are serial: no file on "
                           f"{comm.size} ranks")
    io = adios.DeclareIO(io_name)
    io.SetEngine(VTX_ENGINE)
    if params:
        io.SetParameters({k: str(v) for k, v in params.items()})
    return adios, io, io.Open(str(path), mode)


def _vtk_schema(name: str) -> str:
    """The VTK XML data model of a VTX file (as DOLFINx writes it): the variable ``step`` is
    the time, ``geometry``, ``connectivity`` and ``types`` the grid, ``name`` the point
    data."""
    return ('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1">\n'
            '  <UnstructuredGrid>\n'
            '    <Piece NumberOfPoints="NumberOfNodes" NumberOfCells="NumberOfCells">\n'
            '      <Points>\n        <DataArray Name="geometry" />\n      </Points>\n'
            '      <Cells>\n        <DataArray Name="connectivity" />\n'
            '        <DataArray Name="types" />\n      </Cells>\n'
            '      <PointData>\n        <DataArray Name="TIME">step</DataArray>\n'
            '        <DataArray Name="vtkOriginalPointIds" />\n'
            '        <DataArray Name="vtkGhostType" />\n'
            f'        <DataArray Name="{name}" />\n      </PointData>\n'
            '    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n')


def vtx_times(path: Path) -> list[float]:
    """The time of each step of a VTX file (read on the calling rank alone)."""
    from mpi4py import MPI

    b = _adios2()
    adios, io, eng = _open(b, MPI.COMM_SELF, path, b.Mode.ReadRandomAccess, f"times:{path}")
    try:
        v = io.InquireVariable("step")
        out = []
        for k in range(v.Steps() if v else 0):
            v.SetStepSelection([k, 1])
            a = np.zeros(1)
            eng.Get(v, a, b.Mode.Sync)
            out.append(float(a[0]))
        return out
    finally:
        eng.Close()


def write_vtx_step(path: Path, u, t: float, name: str, units: str = "", length: float = 1.0,
                   length_unit: str = "", value: float = 1.0, append: bool = False,
                   after: float | None = None) -> None:
    """The Lagrange function ``u`` as one step (time ``t``) of the VTX file ``path``;
    collective on u's communicator.

    The grid (the nodes of u's space times ``length``, its Lagrange cells) is written at
    every step, so the mesh may change from one step to the next; the values are u times
    ``value`` (a 2-vector padded to 3 components). ParaView opens the file as a time series
    (TIME = ``t``). ``append``: add a step (a new file if there is none), else start the file
    anew; with ``after``, the steps later than ``after`` are dropped first (a run resumed
    from its checkpoint at ``after``). ``units``, ``length_unit``: attributes
    ``<name>/units`` and ``length_unit`` of the file.
    """
    import dolfinx.plot

    path = Path(path)
    comm = u.function_space.mesh.comm
    b = _adios2()
    exists = comm.bcast(path.exists() if comm.rank == 0 else None, root=0)
    params = {}
    if append and exists and after is not None:
        keep = None
        if comm.rank == 0:
            keep = sum(1 for s in vtx_times(path) if s <= after + 1e-12 * max(1.0, abs(after)))
        params["AppendAfterSteps"] = comm.bcast(keep, root=0)
    mode = b.Mode.Append if append and exists else b.Mode.Write
    V = u.function_space
    imap, bs = V.dofmap.index_map, V.dofmap.index_map_bs
    n_own, n_all = imap.size_local, imap.size_local + imap.num_ghosts
    topo, types, x = dolfinx.plot.vtk_mesh(V)
    nper = int(topo[0]) if len(topo) else 0
    cells = np.asarray(topo, dtype=np.int64).reshape(-1, nper + 1)
    x = np.ascontiguousarray(x[:n_all] * length, dtype=np.float64)
    vals = np.real(u.x.array).reshape(-1, bs)[:n_all] * value
    ncomp = 3 if bs in (2, 3) else bs
    data = np.zeros((n_all, ncomp))
    data[:, :bs] = vals
    ghost = np.zeros(n_all, dtype=np.uint8)
    ghost[n_own:] = 1
    orig = imap.local_to_global(np.arange(n_all, dtype=np.int32)).astype(np.int64)
    ctype = np.array([types[0] if len(types) else 0], dtype=np.uint32)
    adios, io, eng = _open(b, comm, path, mode, f"vtx:{path}", params)
    try:
        if mode == b.Mode.Write:
            io.DefineAttribute("vtk.xml", _vtk_schema(name))
            if units:
                io.DefineAttribute(f"{name}/units", units)
            if length_unit:
                io.DefineAttribute("length_unit", length_unit)
        eng.BeginStep()

        def put(key, arr, local=True):
            """A local array (this rank's block), or a single value of the step."""
            arr = np.ascontiguousarray(arr)
            var = io.DefineVariable(key, arr, [], [], list(arr.shape) if local else [], False)
            eng.Put(var, arr, b.Mode.Sync)

        def put_local_value(key, val):
            arr = np.array([val], dtype=np.uint32)
            var = io.DefineVariable(key, arr, [b.LocalValueDim], [], [], False)
            eng.Put(var, arr, b.Mode.Sync)

        put("step", np.array([float(t)]), local=False)
        put("types", ctype, local=False)
        put_local_value("NumberOfNodes", n_all)
        put_local_value("NumberOfCells", len(cells))
        put_local_value("NumberOfEntities", len(cells))
        put("geometry", x)
        put("connectivity", cells)
        put("vtkOriginalPointIds", orig)
        put("vtkGhostType", ghost)
        put(name, data)
        eng.EndStep()
    finally:
        eng.Close()


def read_vtx(path: Path, name: str) -> list[dict]:
    """The steps of a VTX file written by :func:`write_vtx_step` (or DOLFINx), read on the
    calling rank alone: per step {"t", "x" (points, n × 3), name (values, n × components)},
    each node once (the ghost copies of other ranks' nodes dropped)."""
    from mpi4py import MPI

    b = _adios2()
    adios, io, eng = _open(b, MPI.COMM_SELF, path, b.Mode.ReadRandomAccess, f"read:{path}")
    try:
        def blocks(key, k):
            var = io.InquireVariable(key)
            var.SetStepSelection([k, 1])
            out = []
            for i, info in enumerate(eng.BlocksInfo(key, k)):
                count = [int(c) for c in str(info["Count"]).split(",") if c]
                var.SetBlockSelection(i)
                a = np.zeros(count, dtype=_NUMPY[var.Type()])
                eng.Get(var, a, b.Mode.Sync)
                out.append(a)
            return out

        steps = []
        tv = io.InquireVariable("step")
        for k in range(tv.Steps()):
            tv.SetStepSelection([k, 1])
            t = np.zeros(1)
            eng.Get(tv, t, b.Mode.Sync)
            xs, vs, gs = blocks("geometry", k), blocks(name, k), blocks("vtkGhostType", k)
            own = np.concatenate([g == 0 for g in gs])
            steps.append({"t": float(t[0]), "x": np.concatenate(xs)[own],
                          name: np.concatenate(vs)[own]})
        return steps
    finally:
        eng.Close()


_NUMPY = {"double": np.float64, "float": np.float32, "uint8_t": np.uint8,
          "int64_t": np.int64, "uint32_t": np.uint32, "int32_t": np.int32}
