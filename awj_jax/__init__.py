"""awj_jax: differentiable SPH of abrasive waterjet cutting on JAX.

SI units throughout (m, kg, s, Pa, J/kg, K). See README.md for the command
line and DESIGN notes for the physics.
"""

__version__ = "0.1.0"
