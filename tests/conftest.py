"""Fixtures shared by the test modules."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session")
def solved_cpid_ideal():
    """``(problem, result)``: the default problem's continuous model and its tuned cascaded PID, solved once a run.

    Results are frozen, so sharing one cannot leak a test's changes into another.
    """
    import sea_tune as st

    prob = st.default_problem().ideal()
    return prob, st.solve(prob, "cpid")


@pytest.fixture(scope="session")
def solved_cpid_default():
    """``(problem, result)``: the default problem (implementation model) and its tuned cascaded PID, solved once a run."""
    import sea_tune as st

    prob = st.default_problem()
    return prob, st.solve(prob, "cpid")


@pytest.fixture(autouse=True)
def _serial_starts(monkeypatch):
    """Every test (and the commands it starts) solves its starts in one process unless it asks for the fork
    (``forking``): a test that patches the solver with a counter must not lose the child's counts, and the
    choice would otherwise depend on the machine's load (answers are the same either way: tests/test_fork.py)."""
    monkeypatch.setenv("SEA_TUNE_FORK", "0")


@pytest.fixture
def forking(monkeypatch):
    """Fork whatever the machine's load (the choice is about speed only), and under pytest-xdist beside its
    execnet thread (idle in a read; a child runs only the task and the pipe, then ``os._exit``): else the
    README's test command would skip the tests that use it."""
    import os
    import threading

    from sea_tune import _fork

    monkeypatch.setattr(os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    monkeypatch.delenv("SEA_TUNE_FORK", raising=False)
    me = threading.get_ident()
    monkeypatch.setattr(_fork, "_WAITING", {t.ident for t in threading.enumerate() if t.ident != me})
    if not _fork.can_fork():
        pytest.skip("fork not possible here (one core)")


@pytest.fixture
def umask():
    """Set the process umask for one test (call it with the mask), and restore it afterwards."""
    old = os.umask(0o022)
    yield os.umask
    os.umask(old)


# ---------------------------------------------------------------- tiers
#: The acceptance tier (``pytest -m acceptance``): the long runs, each over 20 s on the 2-core machine, that the
#: fast tier (the README's test command, ``-m "not acceptance"``) leaves out. Listed here, in one place, by node
#: id prefix, so the tiers are visible at a glance; each has a shorter sibling in the fast tier named beside it.
ACCEPTANCE = (
    # the implementation-model twins of two noise-RMS tests, 10-12 s each (fast: their [ideal] siblings)
    "tests/test_noise_rms.py::test_a_lifted_bound_first_does_not_drop_the_constraint_later[implementation]",
    "tests/test_noise_rms.py::test_a_rebound_nlp_is_a_fresh_build_bit_for_bit[implementation]",
    # a robust solve's report, 12 s (fast: test_analyze_report_on_the_default_problem)
    "tests/test_report_cli.py::test_solve_report_on_the_default_problem",
    # the CLI's unreachable scheduler, 11 s (fast: test_unreachable_scheduler_is_a_user_error_within_10_s)
    "tests/test_fronts.py::test_cli_unreachable_scheduler_exits_2_and_writes_nothing",
    # the tuning notebook: three robust solves in a kernel, 17-26 s (fast: the other four notebooks)
    "tests/test_notebooks.py::test_notebook_executes_with_its_figures_in_under_a_minute[03-tuning]",
    # the robust default's study over 73 plants and the reference's feasibility in 18 scenarios for four
    # controllers (fast: the box, the float32 and margin checks, robustness 0 against the record)
    "tests/test_robust_default.py::test_the_default_cpid_passes_the_robustness_study",
    "tests/test_robust_default.py::test_the_reference_is_a_feasible_point_of_the_robust_spec",
    # the slowest zoo reference in 18 scenarios, 26 s (fast: the other eleven of its three actuators)
    "tests/test_zoo.py::test_reference_is_feasible_for_the_default_spec[valkyrie_rotary-pd-dob]",
    # step targets through the CLI: robust solves at 5 % (infeasible, then with a budget lifted) and at the reference's
    # overshoot - 1 %, and the overshoot fronts (fast: test_step_tuning.py's nominal solves, test_step_fronts.py's plans)
    "tests/test_step_tuning.py::test_acceptance_five_percent_on_the_default_problem",
    "tests/test_step_tuning.py::test_acceptance_the_reference_cpid_refused_then_tuned_robustly",
    "tests/test_step_tuning.py::test_acceptance_overshoot_front_three_points",
    "tests/test_step_tuning.py::test_acceptance_overshoot_front_ten_points",
    "tests/test_step_tuning.py::test_acceptance_overshoot_settling_and_rise_together",
    # a binding nominal bound with the fine simulation: 15-23 s on a loaded machine (fast: the reference's bound)
    "tests/test_step_tuning.py::test_a_nominal_overshoot_bound_is_proved_and_confirmed_by_an_independent_simulation",
    # 66 spawns of the console script, a signal every 10 ms of its start-up (fast: ..._is_an_interrupt, every 20 ms)
    "tests/test_interrupts.py::test_a_signal_during_start_up_is_an_interrupt_every_10_ms",
    # the six 20-point fronts and their cold re-solves (fast: test_small_fronts_are_certified_and_nondominated,
    # test_executors_agree_bit_for_bit, test_implementation_model_front)
    "tests/test_fronts.py::test_implementation_model_fronts_are_certified_and_nondominated",
    "tests/test_fronts.py::test_a_robust_front_is_certified_in_every_scenario",
    "tests/test_fronts.py::test_implementation_model_paper_tunings_are_outside_the_fronts_spec",
    "tests/test_fronts.py::test_points_are_certified_and_nondominated",
    "tests/test_fronts.py::test_paper_tunings_lie_on_or_behind_the_front",
    "tests/test_fronts.py::test_three_points_of_each_front_match_a_cold_solve",
    # 30 random problems through the tuner (fast: the tuner tests on the paper's problems)
    "tests/test_tuner_properties.py::test_certified_or_failure_status",
    # seed independence with 4 to 16 starts (fast: the single-start cases [3-1])
    "tests/test_tuner.py::test_answer_does_not_depend_on_seed_or_starts_ideal[7-4]",
    "tests/test_tuner.py::test_answer_does_not_depend_on_seed_or_starts_ideal[13-8]",
    "tests/test_tuner.py::test_answer_does_not_depend_on_seed_or_starts_ideal[4-16]",
    "tests/test_tuner.py::test_answer_does_not_depend_on_seed_or_starts_implementation[7-8]",
    # every corner of a 2 x 2 scenario box, tuned (fast: the default two-delay scenarios of every solve)
    "tests/test_tuner.py::test_scenario_robust_tuning_holds_in_every_corner",
    # the reference design feasible for the default spec, and `analyze`, on every zoo actuator (fast: the same tests
    # on three actuators that span the zoo, test_reference_is_feasible_for_the_default_spec, test_every_zoo_file_analyzes)
    "tests/test_zoo.py::test_reference_is_feasible_for_the_default_spec_on_the_whole_zoo",
    "tests/test_zoo.py::test_every_zoo_file_analyzes_on_the_whole_zoo",
    # a whole impedance identification written to CSV and read back (fast: tests/test_bench_cli.py's others)
    "tests/test_bench_cli.py::test_log_round_trip_gives_the_same_points",
    # a 317 MB CSV written, then identify interrupted (the fast tier checks that it streams)
    "tests/test_bench_truth.py::test_signal_stops_identify_within_a_second",
    # sea-tune serve: SIGKILL and restart with 20 jobs (17 s), the page in Chromium (16-22 s), 200 jobs under 50 pollers
    # (45-55 s), a pareto job on a Dask LocalCluster (19 s) (fast: tests/test_service.py, the API and SIGTERM)
    "tests/test_service_acceptance.py::test_sigkill_and_restart_lose_nothing",
    "tests/test_service_acceptance.py::test_the_page_in_chromium_uploads_solves_plots_and_downloads_a_header_that_compiles",
    "tests/test_service_acceptance.py::test_load_200_jobs_50_pollers",
    "tests/test_service_acceptance.py::test_dask_scheduler_gives_a_pareto_job_identical_to_the_local_pool",
    # fast-tier tests of 9-16 s with fast siblings (a fresh clone's fast tier took 297 s of pytest on a quiet machine):
    # the three executors on one front (fast: the pool fixture's fronts), the nominal implementation front (acceptance:
    # the robust 20-point fronts), the nominal cpid at its reference's overshoot - 1 % (acceptance: the robust one), the
    # CLI's infeasible exit 1 (fast: test_trust_numbers' and test_noise_rms' infeasibility words), seed 3 with one start
    # (fast: seed 7 with eight)
    "tests/test_fronts.py::test_executors_agree_bit_for_bit",
    "tests/test_fronts.py::test_implementation_model_front",
    "tests/test_step_tuning.py::test_the_reference_cpid_bound_is_then_met_by_a_certified_design",
    "tests/test_cli.py::test_solve_infeasible_exit_1_with_conflict_in_words",
    "tests/test_tuner.py::test_answer_does_not_depend_on_seed_or_starts_implementation[3-1]",
    # and, 511 s of fast-tier test time being too close to 5 minutes on two workers: the limit-value fuzzing of both
    # models (fast: test_tune_limit_boundaries and the other bad-input cases), mrac certified at delay n and n+1
    # (fast: the other eight), notebooks 04 and 05 (fast: 01 and 02), the 10 s wait for an unreachable scheduler, and
    # an infeasibility naming its scenario (fast: test_noise_rms' and test_objective's infeasibility words)
    "tests/test_bad_input.py::test_values_at_the_limits_run",
    "tests/test_implementation.py::test_tuned_designs_are_certified_at_delay_n_and_n_plus_1[mrac]",
    "tests/test_notebooks.py::test_notebook_executes_with_its_figures_in_under_a_minute[04-fronts]",
    "tests/test_notebooks.py::test_notebook_executes_with_its_figures_in_under_a_minute[05-bench]",
    "tests/test_fronts.py::test_unreachable_scheduler_is_a_user_error_within_10_s",
    "tests/test_trust_numbers.py::test_an_infeasibility_quotes_the_scenario_that_fails",
    # and, a fresh clone's fast tier having taken 164-238 s of pytest (198-291 s with the install) on the same
    # machine: the default solve's table (fast: the golden solve_cpid, the same command with --json), robustness 0
    # bit for bit (fast: the golden solve_cpid_nominal), and max_db on the implementation model (fast: on the ideal one)
    "tests/test_cli.py::test_solve_default_summary_and_exit_0",
    "tests/test_robust_default.py::test_robustness_zero_reproduces_the_nominal_optimum",
    "tests/test_objective.py::test_max_db_on_the_implementation_model_nominal",
)


#: the modules that take longest, run first: with ``--dist loadfile`` (each module on one worker, so that its
#: fixtures are computed once) the tier ends when its last module does, so the long ones must not come last
LONG_FIRST = ("test_zoo.py", "test_implementation.py", "test_tuner.py", "test_fronts.py", "test_firmware.py",
              "test_bench_truth.py", "test_export_safety.py", "test_robust_default.py", "test_objective.py",
              "test_cli.py", "test_report_cli.py", "test_report.py")  # the fast tier's per-module sums, largest first


#: timed acceptance runs that measure latency, so need the machine to themselves: the acceptance tier runs them by
#: themselves after the rest (``-m "acceptance and not alone"``, then ``-m alone``). Beside a 20-point front on the
#: other worker, the service's p95 poll was 60 ms in a fresh clone's CI; alone, 9-11 ms
ALONE = ("tests/test_service_acceptance.py::test_load_200_jobs_50_pollers",)


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda it: rank.get(it.nodeid.split("::")[0].rsplit("/", 1)[-1], len(rank)))  # stable: order kept
    for item in items:
        if item.nodeid.startswith(ACCEPTANCE):
            item.add_marker(pytest.mark.acceptance)
        if item.nodeid.startswith(ALONE):
            item.add_marker(pytest.mark.alone)
