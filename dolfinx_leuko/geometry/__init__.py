"""Geometry: cell shapes and gmsh meshes of the fluid domains (gmsh on rank 0 only)."""
