"""Data between the problems on the moving ring.

The exterior flow's traction and the shape (:mod:`.exterior`); the cytoplasm's condensed
operator in the shell's Newton solve (:mod:`.interior`).
"""
