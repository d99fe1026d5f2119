"""Forms compiled once and instantiated on any mesh of the same cell type and degree.

A remeshed solve (a new cell shape every time step) must neither recompile nor leak: a
:class:`FormTemplate` compiles a UFL form written on abstract spaces (``ufl.Mesh``,
``ufl.FunctionSpace``, ``ufl.Coefficient``, ``ufl.Constant``) once, and ``create`` binds it to
the spaces, functions and constants of a concrete mesh (``dolfinx.fem.create_form``).
"""

from __future__ import annotations

from mpi4py import MPI

import basix.ufl
import dolfinx
import numpy as np
import ufl
from dolfinx.fem import IntegralType

DEFAULT_OPTIONS = {"scalar_type": np.float64}


def abstract_domain(cell: str = "triangle", degree: int = 2, gdim: int = 2) -> ufl.Mesh:
    """An abstract UFL mesh (no data) of the given cell and geometry degree."""
    return ufl.Mesh(basix.ufl.element("Lagrange", cell, degree, shape=(gdim,)))


class FormTemplate:
    """A UFL form on abstract spaces, compiled once (collective on ``comm``)."""

    def __init__(self, comm: MPI.Comm, form: ufl.Form, options: dict | None = None):
        self.ufl_form = form
        self.compiled = dolfinx.fem.compile_form(comm, form, form_compiler_options={
            **DEFAULT_OPTIONS, **(options or {})})
        self._coefficients = set(ufl.algorithms.extract_coefficients(form))
        self._constants = set(ufl.algorithms.analysis.extract_constants(form))
        self._ids = {
            kind: sorted({itg.subdomain_id() for itg in form.integrals_by_type(kind)})
            for kind in ("exterior_facet", "interior_facet", "cell")
        }

    def create(self, spaces: list, mesh, coefficients: dict, constants: dict,
               facet_tags=None) -> dolfinx.fem.Form:
        """Bind to a mesh: ``coefficients`` and ``constants`` map abstract to concrete.

        Entries of the maps that the form does not use are ignored.
        """
        coefficients = {k: v for k, v in coefficients.items() if k in self._coefficients}
        constants = {k: v for k, v in constants.items() if k in self._constants}
        subdomains: dict = {}
        ext = [i for i in self._ids["exterior_facet"] if i != "everywhere"]
        if ext:
            if facet_tags is None:
                raise ValueError("this form integrates over tagged facets: give facet_tags")
            fdim = mesh.topology.dim - 1
            mesh.topology.create_connectivity(fdim, mesh.topology.dim)
            subdomains[IntegralType.exterior_facet] = [
                (int(i), dolfinx.fem.compute_integration_domains(
                    IntegralType.exterior_facet, mesh.topology, facet_tags.find(int(i)), fdim))
                for i in ext
            ]
        return dolfinx.fem.create_form(self.compiled, spaces, mesh, subdomains, coefficients,
                                       constants)
