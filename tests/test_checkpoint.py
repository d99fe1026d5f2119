"""Checkpoints any rank count can resume: a run checkpointed in serial and resumed on 2 ranks
follows the serial resume to solver tolerance."""

import shutil
from pathlib import Path

from mpi4py import MPI

import numpy as np
import pandas as pd
import pytest

SCENE = ('kind = "adhesion"\nname = "ck"\n[shape]\ncontact_length = "1.5 um"\n'
         '[mesh]\nedge = "40 nm"\nmargin = "0.3 um"\n'
         '[time]\nfirst_step = "0.005 s"\nend = "0.01 s"\nfields_every = "1 s"\n'
         # t0 to 4 pm, as the tiny studies: both resumes start from one checkpoint
         '[solver]\ntol = 1e-6\n[output]\nfigures = false\n')


@pytest.mark.parallel
@pytest.mark.skipif(MPI.COMM_WORLD.size != 2, reason="on 2 MPI ranks (./leuko test)")
def test_serial_checkpoint_resumes_on_two_ranks(tmp_path_factory):
    import dolfinx_leuko.runners.adhesion  # noqa: F401  (PETSc starts on all ranks together)
    from dolfinx_leuko import runners
    from dolfinx_leuko.scene import load_scene

    world = MPI.COMM_WORLD
    tmp = Path(world.bcast(str(tmp_path_factory.mktemp("ck")) if world.rank == 0 else None))
    if world.rank == 0:
        (tmp / "s.toml").write_text(SCENE)
    world.barrier()
    scene = load_scene(tmp / "s.toml")
    later = load_scene(tmp / "s.toml", ['time.end="0.02 s"'])
    # each rank: to t = 0.01 s in serial, then on to 0.02 s in serial (both ranks, so that
    # both compile the same forms in the same order before they work together)
    mine = tmp / f"serial{world.rank}"
    runners.run(scene, mine, MPI.COMM_SELF)
    if world.rank == 0:
        shutil.copytree(mine, tmp / "two")
        info = (tmp / "two" / "checkpoint" / "info.json").read_text()
        assert '"ranks": 1' in info
    runners.run(later, mine, MPI.COMM_SELF, resume=mine)
    world.barrier()
    summary = runners.run(later, tmp / "two", world, resume=tmp / "two")  # on 2 ranks
    if world.rank == 0:
        a = pd.read_csv(tmp / "serial0" / "history.csv")
        b = pd.read_csv(tmp / "two" / "history.csv")
        assert len(a) == len(b) == summary["steps"] + 1 and a["t_s"].iloc[-1] == 0.02
        assert len(a[a["t_s"] > 0.01 + 1e-12]) >= 1  # steps taken after the resume
        # the same steps and states: lengths to 1e-9 µm, the area constraint kept
        for col in ("t_s", "contact_length_um", "shape_ratio", "tension_zone_um",
                    "edge_stretch_nm"):
            assert np.allclose(a[col], b[col], rtol=0, atol=1e-9), col
        assert b["area_error"].abs().max() < 1e-10
