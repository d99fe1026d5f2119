from mpi4py import MPI
import numpy as np, math
from petsc4py import PETSc
import dolfinx.fem.petsc as fp
from dolfinx.cpp.la.petsc import get_local_vectors, scatter_local_vectors
from dolfinx_leuko.geometry.ring import ring_mesh, RingSizes
from dolfinx_leuko.problems.shell import Shell, ShellMaterial, NAMES
comm = MPI.COMM_WORLD
r = ring_mesh(comm, RingSizes(coarse=2*math.pi/8, fine=2*math.pi/8))
sh = Shell(r, ShellMaterial(E=10.0, T_pre=0.5), area=3.0, rigid=True)
rng = np.random.default_rng(0)
for f in sh.w: f.x.array[:] = 0.0
import os
if os.environ.get("ZERO"): sh.w[int(os.environ["ZERO"])].x.array[:] = 0.0
maps = [(f.function_space.dofmap.index_map, f.function_space.dofmap.index_map_bs) for f in sh.w]
def resid():
    b = fp.create_vector_block(sh.F); fp.assemble_vector_block(b, sh.F, sh.J, bcs=[]); return b.array.copy()
A = fp.create_matrix_block(sh.J); fp.assemble_matrix_block(A, sh.J, bcs=[]); A.assemble()
Ad = A.convert("dense").getDenseArray()
x0 = [f.x.array.copy() for f in sh.w]
r0 = resid()
N = len(r0); eps=1e-7
Jfd = np.zeros((N,N))
off = 0
sizes=[f.function_space.dofmap.index_map.size_local*f.function_space.dofmap.index_map_bs for f in sh.w]
col=0
for k,f in enumerate(sh.w):
    for i in range(sizes[k]):
        f.x.array[i] += eps
        Jfd[:, col] = (resid()-r0)/eps
        f.x.array[i] -= eps
        col+=1
print(N, np.abs(Ad-Jfd).max(), np.abs(Ad).max())
offs = np.cumsum([0]+sizes)
for a in range(len(sizes)):
    for b in range(len(sizes)):
        d = np.abs(Ad[offs[a]:offs[a+1], offs[b]:offs[b+1]] - Jfd[offs[a]:offs[a+1], offs[b]:offs[b+1]]).max()
        if d > 1e-5: print(NAMES[a], NAMES[b], d)
print("cond", np.linalg.cond(Ad))
a, b = 0, 2
blkA = Ad[offs[a]:offs[a+1], offs[b]:offs[b+1]]; blkF = Jfd[offs[a]:offs[a+1], offs[b]:offs[b+1]]
i, j = np.unravel_index(np.argmax(np.abs(blkA-blkF)), blkA.shape)
print(i, j, blkA[i, j], blkF[i, j])
print(np.round(blkA[:6,:6],4)); print(np.round(blkF[:6,:6],4))
