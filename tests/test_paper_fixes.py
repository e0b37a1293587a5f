"""Fixes that came with the paper's study: FASTSMC's psi per joint, eq. 17's beta0 > 1 checked,
and the gains of the task-space impedance MPC (eqs. 35-36)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cycle_runner.cosim import CosimError, FMUInstance
from cycle_runner.fmu_parameters import controller_parameters
from cycle_runner.fmus import build_fmu
from cycle_runner.laws import LAWS as REGISTRY
from cycle_runner.mpc import impedance_mpc_gains
from cycle_runner.robot import two_link_arm
from cycle_runner.variables import LAWS

H = 1e-3


def _controller(params: dict) -> FMUInstance:
    c = FMUInstance(build_fmu("controller", 2), "controller")
    c.set_parameters(controller_parameters(two_link_arm(), LAWS["fastsmc"], params))
    return c


def test_fastsmc_psi_is_per_joint():
    """With the inputs held, sigma_i = psi_i theta_i (1 - exp(-beta h)) after the first step
    (theta(0) captured there): the same theta on both joints gives sigma_2 / sigma_1 = psi_2 / psi_1."""
    c = _controller({"fastsmc_psi": np.array([1.0, 3.0])})
    try:
        c.set_parameters({"q": np.array([0.51, 0.51]), "q_ref": np.array([0.5, 0.5])})
        c.initialize()
        for k in range(2):
            assert c.c_do_step(c.component, k * H, H, 1) == 0
        s = c.get_real("sigma")
        theta = 5.0 * 0.01 * (1.0 - np.exp(-5.0 * H))          # lambda e (1 - exp(-beta h))
        np.testing.assert_allclose(s, [theta, 3.0 * theta], rtol=1e-9)
    finally:
        c.free()


def test_scenario_psi_means_every_joint():
    fmu = REGISTRY["fastsmc"].fmu_gains(type("C", (), {"gains": {"psi": 2.5}})(), H, 4)
    np.testing.assert_array_equal(fmu["fastsmc_psi"], np.full(4, 2.5))


def test_beta0_above_one_is_checked_by_the_fmu():
    c = _controller({"beta0": 0.9, "mu": 0.2})          # mu < 1/beta0 holds, beta0 > 1 does not
    try:
        with pytest.raises(CosimError, match="beta0"):
            c.initialize()
    finally:
        c.free()


def test_beta0_above_one_is_checked_in_the_scenario(tmp_path, capsys):
    from cycle_runner.cli import main
    src = (Path(__file__).resolve().parents[1] / "scenarios" / "two_link.yaml").read_text()
    f = tmp_path / "s.yaml"
    f.write_text(src.replace("      beta0: 1.99", "      beta0: 1.0"))
    assert main(["validate", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "fastsmc.beta0" in err and "(1, 100]" in err, err


@pytest.mark.parametrize("horizon", [0, 1, 5, 40])
def test_impedance_mpc_gains_minimise_eq_35(horizon):
    """The first move equals the least-squares minimum of sum_j sigma'_j^2 found numerically."""
    k, d = 3000.0, 85.0
    kx, dx = impedance_mpc_gains(H, k, d, horizon)
    rng = np.random.default_rng(horizon)
    for eps, deps in rng.normal(size=(3, 2)):
        t = np.arange(horizon + 1) * H
        alpha = 1 + d * t + k * t * t / 2
        beta = d * deps + k * (eps + t * deps)
        w_star = float(np.linalg.lstsq(alpha[:, None], -beta, rcond=None)[0][0])
        assert w_star == pytest.approx(-(kx * eps + dx * deps), rel=1e-12, abs=1e-12)
    if horizon == 0:
        assert (kx, dx) == (k, d)
    else:
        assert kx < k
