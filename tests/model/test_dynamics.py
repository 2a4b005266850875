"""The arm dynamics the joint commands rely on: the inverse dynamics (bat_opt.model.arm) is the
Lagrangian of the energy model, and the closed-form braking distance (bat_opt.model.braking) is
Ruckig's."""

import numpy as np
import pytest

from bat_opt.model.arm import energy, inverse_dynamics
from bat_opt.model.braking import braking_distance
from bat_opt.trajectory.base import Limits
from bat_opt.trajectory.ruckig_swing import ruckig_calculate, ruckig_input

from conftest import ARM


def test_inverse_dynamics_is_lagrange():
    """tau = d/dt dL/dqdot - dL/dq of the same T and U as the energy model 'rigid', with the
    derivatives taken symbolically (CasADi) from bat_opt.model.arm.energy itself."""
    import casadi as ca

    q, qd, qdd = ca.SX.sym("q", 2), ca.SX.sym("qd", 2), ca.SX.sym("qdd", 2)
    T = energy(ARM, q[0], q[1], qd[0], qd[1], "rigid") - energy(ARM, q[0], q[1], 0.0, 0.0, "rigid")
    L = T - energy(ARM, q[0], q[1], 0.0, 0.0, "rigid")
    p = ca.gradient(L, qd)
    tau = ca.jacobian(p, q) @ qd + ca.jacobian(p, qd) @ qdd - ca.gradient(L, q)
    f = ca.Function("tau", [q, qd, qdd], [tau])
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.uniform(-3, 3, 6)
        np.testing.assert_allclose(np.array(inverse_dynamics(ARM, *x[:2], *x[2:4], *x[4:] * 10)),
                                   np.array(f(x[:2], x[2:4], x[4:] * 10)).ravel(), rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("v0", [0.01, 0.05, 0.3, 0.85, 2.0, 4.5])
def test_braking_distance_is_ruckigs(v0):
    """The closed-form braking distance (used by the follow-through constraint) against the
    Ruckig velocity-interface brake it models."""
    limits = Limits.of(ARM)
    traj, why = ruckig_calculate(ruckig_input((0.0, 0.0), (v0, v0), (0.0, 0.0), limits, interface="velocity"))
    assert traj is not None, why
    end = traj.at_time(traj.duration)[0]
    for k in range(2):
        assert end[k] == pytest.approx(braking_distance(v0, ARM.phi[k], ARM.jerk[k]), rel=1e-9, abs=1e-12)
