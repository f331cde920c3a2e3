"""Shared fixtures: float64 switched on per test or per module, and the x64 mode kept from leaking.

Building a float64 scene needs JAX's x64 mode on and never switches it (awj_jax.precision): a test that
builds one takes :func:`x64` (the scoped switch, ``awj_jax.precision.float64()``, for the test), and a
module fixture that builds one takes :func:`x64_module` (for the module). The command line, called
in-process, switches the mode on for the whole process; two autouse fixtures keep that from reaching
another test: each module starts with the setting the process had before it and gives it back at its end,
and each test gives back the setting it found.

The tests call the command line in-process, and the command line turns on JAX's persistent compilation
cache for the whole process (awj_jax/compile_cache.py). The suite turns it off (AWJ_COMPILE_CACHE=off,
which subprocesses inherit): tests do not write into the user's cache, and two xdist workers do not share
one folder that JAX writes without locking. tests/test_compile_cache.py sets the variable itself.

Three tiers of tests:

* the default suite (``python -m pytest -n 2 -q``), bounded to about 15 minutes on 2 CPU cores;
* ``heavy``: checks that matter but take over about 30 s each alone on 2 cores (finite-difference gradient
  checks, kill-and-resume, Monte Carlo, validation runs, notebooks). :data:`HEAVY` names them in one table
  and :func:`pytest_collection_modifyitems` marks them; CI runs them in a separate, bounded step
  (``python -m pytest -n 2 -q -m heavy``, see ``.ci/run``);
* ``slow``: long studies run on demand (``-m slow``), not in CI.
"""

from __future__ import annotations

import os

import jax
import pytest

os.environ["AWJ_COMPILE_CACHE"] = "off"


# node-id prefixes (file, or file::test) of the heavy tier; a whole file where its module fixture is the cost
HEAVY = (
    "tests/test_montecarlo.py",
    "tests/test_compile_cache_warm.py",
    "tests/test_montecarlo_dask.py::test_a_worker_killed_mid_task_costs_its_task_and_the_file_is_bitwise_the_in_process_one",
    "tests/test_montecarlo_dask.py::test_the_client_killed_mid_run_then_resumed_is_bitwise_the_in_process_run",
    "tests/test_notebooks.py",
    "tests/test_indenter_impact.py::test_the_coarse_sph_crater_is_near_the_finite_elements",
    "tests/test_fitting.py::test_identical_twin_crater_recovers_what_the_data_constrain",
    "tests/test_fitting_cluster.py::test_an_ensemble_fit_through_two_workers_equals_the_in_process_fit",
    "tests/test_rigid.py::test_grad_of_grain_position_matches_finite_differences",
    "tests/test_rigid.py::test_grain_in_water_conserves_momentum_and_energy",
    "tests/test_differentiable.py::test_short_cut_kerf_gradient_matches_finite_differences",
    "tests/test_differentiable.py::test_taylor_bar_gradients_match_finite_differences",
    "tests/test_differentiable.py::test_gradients_are_finite_at_isotropic_stress_and_interfaces",
    "tests/test_differentiable.py::test_smooth_damage_relaxation_gives_damage_constants_a_gradient",
    "tests/test_differentiable.py::test_crater_gradients_match_finite_differences",
    "tests/test_validation_solids_1d.py::test_water_on_tc4_interface_stress",
    "tests/test_validation_solids_1d.py::test_elastic_wave_speed",
    "tests/test_rollout.py::test_sigkill_mid_chunk_and_mid_write_and_sigint_then_resume_is_bitwise",
    "tests/test_validation_grains.py::test_tc4_impact_coarse_makes_a_crater_and_rebounds",
    "tests/test_validation_grains.py::test_collision_conserves_momenta_without_interpenetration",
    "tests/test_neighbours.py::test_overflow_is_detected_recovered_and_rerun_from_chunk_start",
    "tests/test_solid_step.py::test_compacted_radial_return_equals_the_return_over_all_rows",
    "tests/test_solid_step.py::test_batch_members_share_one_buffer_and_keep_the_switch",
    "tests/test_solid_step.py::test_solid_box_conserves_momentum_and_energy",
    "tests/test_hard_cases.py::test_water_at_600_m_s_on_tc4",
    "tests/test_validation.py::test_water_hammer_plateau",
    "tests/test_inflow.py::test_mass_books_close_to_round_off",
    "tests/test_grains_in_water.py::test_default_coupling_keeps_energy_and_time_step",
    "tests/test_fuzz.py::test_fuzz_scene_toml_and_arguments",
    "tests/test_neighbour_build.py::test_periodic_box_and_mixed_periodicity",
    "tests/test_total_lagrangian.py::test_coarse_plate_period",
    "tests/test_batch.py::test_batch_equals_separate_runs",
    "tests/test_cutting.py::test_outputs_exist",  # these two share the tiny cutting run (its fixture)
    "tests/test_cutting.py::test_grain_dents_the_target_and_mass_is_accounted",
    "tests/test_cli.py::test_a_blow_up_exits_3_with_its_report_and_keeps_the_partial_file",
    "tests/test_benchmark_solid.py::test_solid_throughput_quick_writes_json",
    "tests/test_contact.py::test_no_contact_out_of_reach_and_within_one_body",
    "tests/test_batch.py::test_a_member_gone_non_finite_is_stopped_and_marked_and_the_other_goes_on",
    "tests/test_batch.py::test_a_stopped_member_stays_stopped_across_a_resume",
    "tests/test_batch.py::test_a_member_whose_energy_grows_is_stopped_by_the_energy_guard",
)


@pytest.hookimpl(tryfirst=True)  # before -m deselects by marker
def pytest_collection_modifyitems(config, items):
    """Mark the tests of :data:`HEAVY` ``heavy`` (a prefix that matches no test is an error: a renamed test
    would otherwise drop silently into the default suite)."""
    used = set()
    for item in items:
        for prefix in HEAVY:
            if item.nodeid == prefix or item.nodeid.startswith((prefix + "::", prefix + "[")):
                item.add_marker(pytest.mark.heavy)
                used.add(prefix)
    files = {item.nodeid.split("::")[0] for item in items}
    unused = [p for p in HEAVY if p not in used and p.split("::")[0] in files]
    picked = any("::" in str(a) for a in config.args)  # tests chosen by node id: the rest of a file is not collected
    if unused and not picked and not config.getoption("keyword") and not config.getoption("lf", False):
        raise pytest.UsageError(f"tests/conftest.py HEAVY names no collected test: {', '.join(unused)}")


def _restore(old: bool) -> None:
    if jax.config.jax_enable_x64 != old:
        jax.config.update("jax_enable_x64", old)


@pytest.fixture(scope="module", autouse=True)
def _x64_per_module():
    old = jax.config.jax_enable_x64
    yield
    _restore(old)


@pytest.fixture(autouse=True)
def _x64_per_test():
    old = jax.config.jax_enable_x64
    yield
    _restore(old)


@pytest.fixture
def x64():
    """Run a test with JAX's x64 mode on (awj_jax.precision.float64(): the setting before it comes back)."""
    from awj_jax import precision

    with precision.float64():
        yield


@pytest.fixture(scope="module")
def x64_module():
    """JAX's x64 mode on for a module: for module fixtures that build a float64 scene, and the tests that use
    what they built."""
    from awj_jax import precision

    with precision.float64():
        yield


@pytest.fixture
def in_precision(precision):
    """For a test parametrized by ``precision``: JAX's x64 mode on for its "float64" runs
    (awj_jax.precision.scope)."""
    from awj_jax import precision as precision_mode

    with precision_mode.scope(precision):
        yield
