"""Total-Lagrangian SPH (TLSPH) for elastic solids: kernel and neighbours in the reference configuration.

The updated-Lagrangian solid (physics/fluid.py + physics/solid.py) re-evaluates kernels at the current
positions and integrates a Jaumann stress rate; bending a thin structure makes it too soft, and in tension
it needs artificial stress. Here, as in Vignjevic, Reveles & Campbell (2006), SPHinXsys and the SMD package
of LAMMPS (Ganzenmueller 2015), everything is referred to the reference configuration X, which is fixed:
the neighbour list, the kernel values and gradients and the gradient correction are computed once, and the
state is the displacement u = x - X. Shapes: N particles, K neighbour slots per particle (padded), 2D plane
strain (F_zz = 1). SI units; masses and volumes are per unit depth (kg/m, m^2).

    F_i = I + sum_j (u_j - u_i) (x) g_ij                 g_ij fixed gradient weights (order 1 or 2)
    E_i = (F_i^T F_i - I) / 2,  S_i = lambda tr(E_i) I + 2 mu E_i,  P_i = F_i S_i   (St Venant-Kirchhoff)
    dv_i/dt = (P_i sum_j g_ij - sum_j P_j g_rev_ij) / rho0_i,  g_rev_ij = V0_j g_ji / V0_i

The force is -1/m_i dW_el/du_i of the discrete strain energy and pairwise antisymmetric; with the
fixed-dt leap-frog, kinetic + elastic energy has a bounded error and no drift.

The modules, each with its equations (imports run downward, config -> scene -> this package):

    reference_configuration  :class:`Reference`, the fixed structure built once (:func:`reference`):
                             neighbours, kernel values and gradients, correction B, gradient weights of
                             order 1 (linear correction) or 2 (quadratic least squares, the default
                             DEFAULT_ORDER = config.TL_GRADIENT_ORDER, the scene's numerics.tl_gradient_order)
    constitutive             F, Green-Lagrange E, St Venant-Kirchhoff S and psi, first Piola P, Cauchy
                             stress, von Mises, J = det F, the hourglass error
    accelerations            :class:`Params`, the stress, hourglass-control, viscous and gravity accelerations
                             (:func:`forces`; DEFAULT_HOURGLASS = config.TL_HOURGLASS and DEFAULT_VISCOSITY =
                             config.TL_VISCOSITY, the scene's numerics.tl_hourglass and tl_viscosity)
    integration              :class:`State`, energies, the kick-drift-kick leap-frog (:func:`step`,
                             :func:`run`), the stable step
    body                     :class:`Body` from a scene (:func:`from_scene`, :func:`with_params`)

``from awj_jax import total_lagrangian as tl`` gives them all: ``tl.from_scene(scene)``, ``tl.run(...)``.
It runs through ``awj validate`` (validation/oscillating_plate.py) and this Python API; ``awj run`` refuses a
total-Lagrangian scene.
"""

from awj_jax.total_lagrangian.accelerations import (
    DEFAULT_HOURGLASS,
    DEFAULT_VISCOSITY,
    Params,
    forces,
    hourglass_acceleration,
    make_params,
    stress_acceleration,
    viscous_acceleration,
)
from awj_jax.total_lagrangian.body import Body, from_scene, with_params
from awj_jax.total_lagrangian.constitutive import (
    cauchy_stress,
    deformation_gradient,
    first_piola,
    green_lagrange,
    hourglass_error,
    jacobian,
    strain_energy_density,
    svk_stress,
    von_mises,
)
from awj_jax.total_lagrangian.integration import State, energies, initial_state, run, stable_dt, step, steps_for
from awj_jax.total_lagrangian.reference_configuration import (
    DEFAULT_ORDER,
    Reference,
    correction_matrix,
    quadratic_weights,
    reference,
    reference_neighbours,
    reverse_slots,
)

__all__ = [
    "DEFAULT_HOURGLASS", "DEFAULT_ORDER", "DEFAULT_VISCOSITY", "Body", "Params", "Reference", "State",
    "cauchy_stress", "correction_matrix", "deformation_gradient", "energies", "first_piola", "forces",
    "from_scene", "green_lagrange", "hourglass_acceleration", "hourglass_error", "initial_state", "jacobian",
    "make_params", "quadratic_weights", "reference", "reference_neighbours", "reverse_slots", "run",
    "stable_dt", "step", "steps_for", "strain_energy_density", "stress_acceleration", "svk_stress",
    "viscous_acceleration", "von_mises", "with_params",
]
