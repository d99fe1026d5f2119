"""dolfinx_leuko: mechanics of leukocyte deformation and adhesion in shear flow.

A FEniCSx implementation of the model of Dong, Cao, Struble & Lipowsky (1999), Ann. Biomed.
Eng. 27:298-312: an elastic ring (the cortical shell) holding a viscous cytoplasm, adhered by
receptor-ligand springs to the vessel wall of a 2D channel flow.
"""

__version__ = "0.1.0"
