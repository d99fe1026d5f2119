from mpi4py import MPI
import numpy as np, time, sys
from dolfinx_leuko.geometry import shapes, channel
from dolfinx_leuko.problems.stationary_flow import StationaryFlow
comm = MPI.COMM_WORLD
H = 7.5
inflow = lambda x: np.vstack([x[1]*(1-x[1]/H), 0*x[0]])
for hc in [0.01]:
  o = shapes.cap(0.5, hc)
  for f in [1, 2, 4]:
    m = channel.channel_mesh(o, H, channel.ChannelSizes(wedge=hc).refined(f))
    t=time.perf_counter()
    fl = StationaryFlow(comm, body_tags={"cell": channel.CELL, "closure": channel.CLOSURE})
    fl._corner_to_body = True
    fl.set_mesh(m, 1.0, 0.0057, {channel.INLET: inflow, channel.WALL: None, channel.TOP: None, channel.CELL: None, channel.CLOSURE: None})
    r = fl.solve()
    F = fl.body_force([channel.CELL, channel.CLOSURE], (0.0, 0.0))
    if comm.rank == 0: print(hc, f, fl.ndofs(), " ".join(f"{k}={v:.6f}" for k,v in F.items()), f"{time.perf_counter()-t:.2f}s", flush=True)
