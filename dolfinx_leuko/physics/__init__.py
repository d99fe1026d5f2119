"""Pure physics: UFL expressions and plain functions; no function spaces, no PETSc."""
