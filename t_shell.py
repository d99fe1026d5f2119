from mpi4py import MPI
import numpy as np, math, time
from dolfinx_leuko.geometry.ring import ring_mesh, RingSizes
from dolfinx_leuko.problems.shell import Shell, ShellMaterial
comm = MPI.COMM_WORLD
for n in [32, 64]:
    t=time.perf_counter()
    r = ring_mesh(comm, RingSizes(coarse=2*math.pi/n, fine=2*math.pi/n))
    sh = Shell(r, ShellMaterial(E=1e6, T_pre=0.0), area=math.pi, rigid=True)
    print("setup", time.perf_counter()-t, sh.reference_length - 2*math.pi, sh.area()-math.pi)
    sh.set_uniform_state(1.0, 0.0, 0.0)
    res = sh.solve()
    print(res.history, sh.diagnostics())
    # small q cos 2theta load
    sh.constants["p_ext"].value = 1.0
    res = sh.solve()
    print(res.history, sh.diagnostics())
