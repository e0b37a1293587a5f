"""The 2-link cycle in a second engine, libcosim (libcosimpy 0.0.6), against the fmpy master.

The case: cycle_runner.robot.two_link_arm(), plant from rest at q0 = (0.5, 0.5)
rad with a sin^2-pulse torque error of 20 %, controller lambda = 5, reference
q_d = (cos 0.5t, 2 sin 0.5t) with its derivatives, F_contact = 0, h = 1 ms,
20 s (20 000 steps).

libcosim is Jacobi with a one-step delay of tau, so it is compared with
CoSimulation(coupling='jacobi'). What the two do identically (each checked
below, bit for bit):

- the tau the plant holds over its first step is the controller's tau after
  initialisation, evaluated at the plant's start outputs (which the FMUs compute
  on demand in initialisation mode) and the first reference row: the master sets
  them before the controller leaves initialisation; libcosim transfers the
  plant's outputs during its initialisation and takes the reference row as
  initial values. It equals Gauss-Seidel's tau at t = 0.
- reference row k (the sample at t_k) reaches the controller before its step
  from t_k: set by the master before fmi2DoStep, applied by libcosim's
  override manipulator at step_commencing of macro-step k.

The time grid is the same too: both count time in whole nanoseconds and
hand the FMUs t_k = (k h_ns) / 1e9 and h_k = t_{k+1} - t_k. (With t_k = k h
instead, t_k differs by one ulp at 13 % of the 1 ms steps and h_k at 99.7 %,
which SMC's boundary-layer gain of 1600 s^-2 grows to ~1e-11 rad in 2.5 s.)
So the two engines agree bit for bit, at 1 ms and at 2^-9 s, for every law;
an fmpy Jacobi loop on the nanosecond grid reproduces both, and the same loop
on the k h grid shows the difference such a master would make.

Gauss-Seidel vs Jacobi in the master (FASTSMC, same case): max |dq| =
3.2e-4 rad while the start transient decays; after 2 s 3.1e-5 rad. Asserted in
(1e-4, 1e-3) and < 1e-4 after 2 s.
"""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("libcosimpy")

from _engine_case import (H, H_DYADIC, LAW_NAMES, PUSH_METHODS, STEPS, TRACKING,  # noqa: E402
                          TRACKING_DEFAULT, carries, jacobi_loop, make_case, master, push_case,
                          push_master, reference)
from cycle_runner.libcosim_runner import libcosim_time_grid, run_libcosim  # noqa: E402

@pytest.fixture(scope="module")
def case():
    return make_case()


def libcosim(case, law: str, steps: int, h: float):
    return run_libcosim(case["controller"], case["plant"], case["cp"][law], case["pp"],
                        reference(steps, h), step=h)


@pytest.fixture(scope="module")
def runs_1ms(case):
    """20 s at 1 ms of every law in libcosim and in the master (Jacobi)."""
    return {law: (libcosim(case, law, STEPS, H), master(case, law, "jacobi", STEPS, H))
            for law in LAW_NAMES}


@pytest.mark.parametrize("law", LAW_NAMES)
def test_libcosim_matches_master_jacobi_at_1ms(runs_1ms, law):
    lc, ms = runs_1ms[law]
    assert lc.q.shape == ms["q"].shape == (STEPS + 1, 2)
    assert np.abs(lc.q - ms["q"]).max() == 0.0
    assert np.abs(lc.tau - ms["tau"]).max() == 0.0
    # and the loop did track
    assert np.abs(lc.q[-1] - reference(STEPS + 1, H)[-1, :2]).max() < TRACKING.get(law, TRACKING_DEFAULT)


def test_held_tau_at_t0_is_the_controllers_tau_at_the_start_pose(case, runs_1ms):
    lc, ms = runs_1ms["fastsmc"]
    # Both engines hand the controller the plant's start outputs and the first reference row
    # during initialisation: the tau the plant holds over step 1 is the one Gauss-Seidel
    # computes at t = 0 (measured [44.80, 11.28] N m: the arm starts 0.5 rad off q_d).
    assert np.array_equal(lc.plant_tau[0], ms["tau_init"])
    gs = master(case, "fastsmc", "gauss-seidel", 2, H)
    assert np.abs(lc.plant_tau[0] - gs["tau"][0]).max() < 1e-12
    assert 40 < lc.plant_tau[0][0] < 50
    # after that the plant holds the controller's tau of the previous step
    assert np.abs(lc.plant_tau[1:] - lc.tau[:-1]).max() == 0.0


@pytest.mark.parametrize("law", LAW_NAMES)
def test_libcosim_equals_master_bit_for_bit_on_a_dyadic_step(case, law):
    steps = 2560  # 5 s at 2^-9 s
    t, h = libcosim_time_grid(steps, 1_953_125)
    assert np.array_equal(t, np.arange(steps) * H_DYADIC) and np.all(h == H_DYADIC)
    if not carries(law, H_DYADIC):   # SMC at its defaults: h k / phi = 3.1 > 1.6
        from cycle_runner.cosim import CosimError
        from cycle_runner.libcosim_runner import LibcosimError
        with pytest.raises(LibcosimError, match="larger than the"):
            libcosim(case, law, steps, H_DYADIC)
        with pytest.raises(CosimError, match="larger than the"):
            master(case, law, "jacobi", steps, H_DYADIC)
        return
    lc = libcosim(case, law, steps, H_DYADIC)
    ms = master(case, law, "jacobi", steps, H_DYADIC)
    assert np.abs(lc.q - ms["q"]).max() == 0.0
    assert np.abs(lc.dq - ms["dq"]).max() == 0.0
    assert np.abs(lc.tau - ms["tau"]).max() == 0.0


def test_the_nanosecond_time_grid_is_what_makes_them_equal_at_1ms(case, runs_1ms):
    steps = 2500  # SMC's largest difference is at t = 2.375 s
    ref = reference(steps, H)
    t_lc, h_lc = libcosim_time_grid(steps)
    lc, ms = runs_1ms["smc"]
    on_libcosim_grid = jacobi_loop(case, "smc", t_lc, h_lc, ref)
    on_master_grid = jacobi_loop(case, "smc", np.arange(steps) * H, np.full(steps, H), ref)
    assert np.abs(on_libcosim_grid - lc.q[:steps + 1]).max() == 0.0
    assert np.abs(on_libcosim_grid - ms["q"][:steps + 1]).max() == 0.0
    # A master on the k h grid would differ by the grid's ulps grown through SMC's loop
    # (measured 1.3e-11 rad over 2.5 s).
    assert 0.0 < np.abs(on_master_grid - ms["q"][:steps + 1]).max() < 1e-9
    # the grids themselves: one-ulp differences
    assert np.abs(t_lc - np.arange(steps) * H).max() <= 2 * np.spacing(steps * H)
    assert np.abs(h_lc - H).max() < 1e-15


def test_gauss_seidel_and_jacobi_differ_by_a_small_bounded_amount(case, runs_1ms):
    _, jac = runs_1ms["fastsmc"]
    gs = master(case, "fastsmc", "gauss-seidel", STEPS, H)
    d = np.abs(gs["q"] - jac["q"]).max(axis=1)
    # measured: 3.2e-4 rad during the start transient; smaller after 2 s
    assert 1e-4 < d.max() < 1e-3
    assert d[2000:].max() < 1e-4


def test_failures_come_back_as_exceptions_not_an_abort(case):
    from cycle_runner.cosim import CosimError
    from cycle_runner.libcosim_runner import LibcosimError
    # An error in libcosim's initialisation would abort the process: the fmpy precheck catches it.
    bad = dict(case["pp"], rigid=False, motor_inertia=[0.0, 0.0])
    with pytest.raises(CosimError, match="motor_inertia") as err:
        run_libcosim(case["controller"], case["plant"], case["cp"]["fastsmc"], bad, reference(10, H))
    assert err.value.status == 3  # fmi2Error
    # An error in a step comes back from libcosim with the step and the FMU's message.
    ref = reference(10, H)
    ref[5, 0] = np.nan
    with pytest.raises(LibcosimError, match=r"step 5 .*q_ref\[1\] = nan"):
        run_libcosim(case["controller"], case["plant"], case["cp"]["fastsmc"], case["pp"], ref)


@pytest.mark.parametrize("method", PUSH_METHODS)
def test_the_push_compensated_in_the_cycle_is_the_same_in_libcosim(method):
    """The controller's own push estimate and compensation (closed_curve, 6 s through the
    push's ramp on): libcosim and the master (Jacobi) give the same trajectory, bit for bit."""
    case = push_case(method)
    lc = run_libcosim(case["controller"], case["plant"], case["cp"], case["pp"], case["ref"], case["force"])
    ms = push_master(case)
    assert np.abs(lc.q - ms["q"]).max() == 0.0
    assert np.abs(lc.tau - ms["tau"]).max() == 0.0
    # and the compensation acted: without it the motors end elsewhere (measured: ~5 mrad)
    off = push_master(case, push_compensation=0)
    assert np.abs(off["q"][-1] - ms["q"][-1]).max() > 1e-3
    assert np.linalg.norm(ms["F_hat"][-1]) > 10.0   # the 20.5 N push, estimated
