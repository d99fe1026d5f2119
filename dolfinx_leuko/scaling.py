"""The one nondimensionalisation used inside the solvers.

In CGS the model's numbers span about eleven orders of magnitude (R_c = 4e-4 cm,
B = 1.15e-9 erg, K_s N_b0 = 5e10 dyn/cm³), which makes absolute Newton tolerances
meaningless. Every solver works in the scales below; every interface (scene files, outputs)
is CGS. Convert with ``value_cgs / scale`` going in and ``value * scale`` coming out.

=================  ==========================  ============================================
quantity           scale                       meaning
=================  ==========================  ============================================
length             ``length = R_c``            cell radius
stress (flow)      ``flow_stress = τ_w``       wall shear stress of the undisturbed flow
velocity (flow)    ``velocity = τ_w R_c / μ``  shear velocity at one cell radius
stress (shell)     ``shell_stress = B / R_c³`` pressure that bends the ring (Lévy: 3 B/R_c³)
tension, force/len ``tension = B / R_c²``
time               ``time = μ_c R_c³ / B``     viscous relaxation of the ring's bending mode
bond density       ``density = N_b0``          equilibrium bond density (eq 10)
=================  ==========================  ============================================

Forces on the cell are forces per unit width times the ring width w (``width``): a flow
force per width in τ_w R_c, a shell force per width in B/R_c², a flow torque in τ_w R_c².
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from dolfinx_leuko.params import Parameters
from dolfinx_leuko.physics.kinetics import equilibrium_bond_density


@dataclass(frozen=True)
class Scaling:
    """Scales (in CGS) for the nondimensional variables; see the module docstring."""

    length: float
    flow_stress: float
    velocity: float
    shell_stress: float
    tension: float
    time: float
    density: float
    width: float

    @classmethod
    def from_parameters(cls, p: Parameters) -> Scaling:
        """The scales of a parameter set."""
        R, B = p.cell_radius, p.bending_stiffness
        return cls(
            length=R,
            flow_stress=p.wall_shear_stress,
            velocity=p.wall_shear_stress * R / p.blood_viscosity,
            shell_stress=B / R**3,
            tension=B / R**2,
            time=p.cytoplasm_viscosity * R**3 / B,
            density=equilibrium_bond_density(
                p.on_rate, p.off_rate, p.receptor_density, p.ligand_density
            ),
            width=p.ring_width,
        )

    def with_flow_stress(self, tau: float) -> Scaling:
        """The scales under another wall shear stress τ_w (dyn/cm²; a flow onset's τ_w0)."""
        return replace(self, flow_stress=tau, velocity=self.velocity * tau / self.flow_stress)

    def flow_force(self, f: float) -> float:
        """F = f τ_w R_c w (dyn) of a flow force per width f (units τ_w R_c)."""
        return f * self.flow_stress * self.length * self.width

    def flow_torque(self, t: float) -> float:
        """T = t τ_w R_c² w (dyn cm) of a flow torque per width t (units τ_w R_c²)."""
        return t * self.flow_stress * self.length**2 * self.width

    def shell_force(self, f: float) -> float:
        """F = f (B/R_c²) w (dyn) of a shell force per width f (units B/R_c²)."""
        return f * (self.tension * self.width)


def reynolds_number(p: Parameters) -> float:
    """Re = ρ U R_c / μ with U = τ_w R_c / μ (the shear velocity at one cell radius)."""
    U = p.wall_shear_stress * p.cell_radius / p.blood_viscosity
    return p.blood_density * U * p.cell_radius / p.blood_viscosity
