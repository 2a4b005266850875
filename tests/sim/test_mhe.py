"""Tests of the moving-horizon estimator (bat_opt.sim.mhe.FlightMHE), a third flight estimator
next to FlightEKF's "ekf" and "ukf" time updates.

The truth is the world's drag flight (bat_opt.model.drag.DragFlight) or, where the test says so,
the equations integrated here by solve_ivp (DOP853, rtol 1e-12). The camera is
bat_opt.sim.world.Camera. Every random draw is seeded. The window's optimum is checked against
scipy's least_squares on the cost written out here. Tolerances are stated where used.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from conftest import random_throws
from bat_opt.model import drag as W
from bat_opt.sim import world
from bat_opt.sim.estimation import (
    TIME_UPDATES,
    EKFConfig,
    EstimationError,
    FlightEKF,
    StepStatus,
    flight_step,
    flight_step_drag_factor,
    wrap_angle,
)
from bat_opt.sim.mhe import FlightMHE

M_BALL = 0.0027
K_BALL = W.Drag.sphere(0.02).k(M_BALL)      # 0.132 1/m
THROW = (3.2, 0.8, -6.0, 3.0, 0.3, 12.0)
NOISY = world.Camera(sigma_position=2e-3, sigma_angle=0.03)
PERFECT = world.Camera(sigma_position=0.0, sigma_angle=0.0)


def config(std=0.3, camera=NOISY, **kw):
    return EKFConfig(drag=K_BALL, sigma_position=camera.sigma_position, sigma_angle=camera.sigma_angle,
                     drag_factor_std=std, **kw)


def run(f, frames):
    return [f.step(r[0], r[1:]) for r in frames]




def true_flight(state, factor):
    return W.DragFlight(state, M_BALL, W.Drag.sphere(0.02, cd=W.SPHERE_CD * factor))


def solve_ivp_states(state0, k, times, g=W.GRAVITY):
    """(x, y, vx, vy, angle, omega) at ``times`` of the drag flight with constant k, by solve_ivp
    (DOP853, rtol 1e-12) from the equations written here (not the filter's RK4)."""
    from scipy.integrate import solve_ivp

    def rhs(_, y):
        s = math.hypot(y[2], y[3])
        return [y[2], y[3], -k * s * y[2], -g - k * s * y[3]]

    sol = solve_ivp(rhs, (0.0, float(times[-1])), list(state0[:4]), method="DOP853", t_eval=times,
                    rtol=1e-12, atol=1e-13)
    return np.column_stack([sol.y.T, state0[4] + state0[5] * times, np.full(len(times), state0[5])])


# --- (a) the drag factor ---------------------------------------------------------------------

@pytest.mark.parametrize("window", [10, 20])
def test_the_drag_factor_converges_on_flights_with_a_known_factor(window):
    """Flights whose drag constant is 0.75, 1 and 1.25 times the nominal (the world's DragFlight),
    seen by the noisy camera for 0.5 s. The MHE is told the nominal drag and a prior std of 0.3.
    On each of 8 throws per factor it ends within 3 of its own standard deviations of the true
    factor, with that std below 0.05, and its window solutions did run. Bug caught: measurement
    residuals weighted by 1 / sigma instead of 1 / sigma^2 (the arrival outweighs the frames and f
    stops learning), an arrival term with the wrong sign, an angle residual that is not wrapped,
    a mean left at the window's first frame instead of flown to the current one."""
    rng = np.random.default_rng(21)
    for factor in (0.75, 1.0, 1.25):
        for state in random_throws(rng, 8):
            frames = NOISY.frames(true_flight(state, factor), 0.0, 0.5, rng)
            mhe = FlightMHE(config(), window=window)
            run(mhe, frames)
            f, sd = mhe.drag_factor
            assert mhe.solutions > 0 and mhe.failures == 0
            assert abs(f - factor) < 3 * sd and sd < 0.05, (factor, f, sd)


# --- (b) a noiseless camera --------------------------------------------------------------------

@pytest.mark.parametrize("std, factor, measure_angle, gaps, start", [
    (0.0, 1.0, True, False, 30),        # six states
    (0.3, 1.25, True, False, 40),       # seven states, a drag factor to find
    (0.0, 1.0, False, True, 30),        # a ball: no angle, with dropped frames and angle-less frames
])
def test_noiseless_camera_gives_the_true_flight(std, factor, measure_angle, gaps, start):
    """A perfect camera and an estimator told the default noise (2 mm, 0.03 rad). From frame 30 on
    (the window of 20 solving since frame 24), or frame 40 with the drag factor to find (the
    flight's curvature needs those frames to pin f; the EKF needs them too: 2 mm/s off at frame 30
    for both), the MHE's state is solve_ivp's true flight (the
    equations integrated here) to the issue's 1e-4 m and 1e-3 m/s. With the angle measured, the
    angle is within 1e-4 rad and omega within 1e-3 rad/s. Bug caught: a mean left at the window's
    first frame instead of flown to the current one (0.13 s off: 0.8 m), an angle residual that is
    not wrapped (the camera reports the angle in [-pi, pi) and the state is continuous, so the
    solve chases a 2 pi jump), the drag factor's column dropped from the chained Jacobian or the
    Gauss-Newton step not taken (f stays where the filter had it), NaN frames that poison the
    solve (it would fail and count a failure)."""
    state = THROW
    frames = PERFECT.frames(true_flight(state, factor), 0.0, 0.4, np.random.default_rng(1))
    if gaps:
        frames[[12, 27, 28, 41], 1:] = np.nan            # dropped frames
        frames[[15, 33], 3] = np.nan                     # frames without an angle
    truth = solve_ivp_states(state, K_BALL * factor, frames[:, 0])
    mhe = FlightMHE(config(std=std, camera=NOISY, measure_angle=measure_angle), window=20)
    for i, row in enumerate(frames):
        mhe.step(row[0], row[1:])
        if i >= start:
            e = mhe.mean - truth[i]
            assert np.max(np.abs(e[:2])) < 1e-4 and np.max(np.abs(e[2:4])) < 1e-3, (i, e)
            if measure_angle:
                assert abs(wrap_angle(e[4])) < 1e-4 and abs(e[5]) < 1e-3, (i, e)
    assert mhe.solutions >= len(frames) - start and mhe.failures == 0
    if std:
        assert abs(mhe.drag_factor[0] - factor) < 1e-2


# --- the window's optimum ------------------------------------------------------------------------

@pytest.mark.parametrize("std", [0.0, 0.3])
def test_the_window_solution_is_the_costs_minimiser(std):
    """After a noisy frame, the state the MHE set is the minimiser of the window cost written out
    here: the arrival term with the stored prior and covariance, plus each held frame's position
    and wrapped angle residuals weighted by the camera's sigmas, the states being the filter's RK4
    map from the window's first frame. scipy's least_squares on that cost, flown to the last frame,
    agrees to 1e-3 of the estimate's own standard deviations. The covariance is that optimum's
    Hessian inverse flown to the last frame by the EKF's time update (the process noise of each
    interval added), to 1e-3 of its entries' scale. Bug caught: a covariance without the window's
    process noise (30 % too small in position here), or not from the Hessian at the optimum, Jacobians chained in the
    wrong order (F_1 F_2 ... instead of F_n ... F_1), a wrong weight (sigma instead of sigma^2, or
    the angle weighted like the position), an arrival term whose sign or covariance is wrong, a
    Gauss-Newton step that is not taken (the mean stays the EKF's)."""
    from scipy.optimize import least_squares

    rng = np.random.default_rng(4)
    frames = NOISY.frames(true_flight(THROW, 1.1), 0.0, 0.3, rng)
    c = config(std=std)
    mhe = FlightMHE(c, window=15)
    run(mhe, frames)
    assert mhe.solutions > 0
    held = list(mhe._frames)
    xa, Pa = held[0][4], held[0][5]
    La_inv = np.linalg.inv(np.linalg.cholesky(Pa))
    step = flight_step if len(xa) == 6 else flight_step_drag_factor

    def flow(x0):
        xs, s = [x0], x0
        for a, b in itertools.pairwise(held):
            s, _ = step(s, b[0] - a[0], c.drag, c.g, c.max_step)
            xs.append(s)
        return xs

    def residuals(x0):
        out = [La_inv @ (x0 - xa)]
        for f, x in zip(held, flow(x0)):
            out.append([(f[1] - x[0]) / c.sigma_position, (f[2] - x[1]) / c.sigma_position,
                        wrap_angle(f[3] - x[4]) / c.sigma_angle])
        return np.concatenate([np.ravel(o) for o in out])

    fit = least_squares(residuals, xa, jac="3-point", x_scale=np.sqrt(np.diag(Pa)), xtol=1e-15,
                        ftol=1e-15, gtol=1e-15)
    x0 = fit.x
    ref = flow(x0)[-1]
    assert np.all(np.abs(mhe._s - ref) < 1e-3 * np.sqrt(np.diag(mhe._P))), (mhe._s - ref)
    # the covariance: the Hessian's inverse at the optimum (the whitened residuals' J^T J) flown
    # frame to frame by the EKF's own time update, which adds each interval's process noise
    s, P = x0, np.linalg.inv(fit.jac.T @ fit.jac)
    s_free, P_free = x0, P
    for a, b in itertools.pairwise(held):
        s, P = TIME_UPDATES["ekf"](mhe, s, P, b[0] - a[0])
        s_free, F = step(s_free, b[0] - a[0], c.drag, c.g, c.max_step)
        P_free = F @ P_free @ F.T
    scale = np.sqrt(np.outer(np.diag(P), np.diag(P)))
    assert np.max(np.abs(mhe._P - P) / scale) < 1e-3
    assert np.max(np.abs(P_free - P) / scale) > 0.05                        # the process noise matters
    # the EKF on the same frames ends elsewhere: the test can tell the two apart
    ekf = FlightEKF(c)
    run(ekf, frames)
    assert np.max(np.abs(ekf._s - ref) / np.sqrt(np.diag(mhe._P))) > 1e-2


# --- (c) prediction ------------------------------------------------------------------------------

def test_prediction_is_no_worse_than_the_ekfs():
    """20 noisy throws (drag factors 0.75, 1, 1.25 in turn), the same frames for both estimators
    (told the nominal drag, drag factor prior 0.3). At every frame from 0.2 s to 0.35 s each
    estimator predicts the position 0.3 s ahead, scored against the world's flight. The MHE's
    (window 20) RMS error is at most 1.2 times the EKF's. Bug caught: a window solution whose drag
    factor stops learning (its column dropped from the chained Jacobian, or the frames weighted by
    1 / sigma so that the arrival dominates), an arrival term with the wrong sign, a mean left at
    the window's first frame instead of flown to the current one."""
    rng = np.random.default_rng(7)
    err = {"ekf": [], "mhe": []}
    for i, state in enumerate(random_throws(rng, 20)):
        truth = true_flight(state, (0.75, 1.0, 1.25)[i % 3])
        frames = NOISY.frames(truth, 0.0, 0.35, rng)
        for name, est in (("ekf", FlightEKF(config())), ("mhe", FlightMHE(config(), window=20))):
            for row in frames:
                est.step(row[0], row[1:])
                if row[0] >= 0.2 - 1e-9:
                    t = est.t + 0.3
                    p = est.predict(t, covariance=False).mean[:2]
                    err[name].append(np.hypot(*(p - np.array(truth.at(t)[:2]))))
    rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in err.items()}
    assert rms["mhe"] <= 1.2 * rms["ekf"], f"RMS 0.3 s ahead: MHE {rms['mhe'] * 1e3:.2f} mm, EKF {rms['ekf'] * 1e3:.2f} mm"


# --- (d) the filter itself until the window fills --------------------------------------------------

@pytest.mark.parametrize("method, std", [("ekf", 0.0), ("ekf", 0.3), ("ukf", 0.3)])
def test_a_window_longer_than_the_flight_is_the_filter_bit_for_bit(method, std):
    """With a window of 200 frames on a 0.5 s flight (76 frames) the MHE never solves. It is then
    FlightEKF with the same config, bit for bit: the same statuses, means and covariances at every
    frame, including a re-initialisation after an outlier burst. The arrival kept with each accepted
    frame is the filter's prior there, its time update from the previous frame, bit for bit. Bug
    caught: keeping the posterior as the arrival (the window would count its first frame twice),
    recording the arrival prior by reference and then modifying it (the filter's state would change under it), a solve
    that starts before the window is full, an override that changes the gate or the update."""
    rng = np.random.default_rng(11)
    frames = NOISY.frames(true_flight(THROW, 1.0), 0.0, 0.5, rng)
    frames[40:45, 1] += 0.5                            # a burst of outliers: rejections, re-initialisation
    c = config(std=std, method=method)
    ekf, mhe = FlightEKF(c), FlightMHE(c, window=200)
    statuses = set()
    for row in frames:
        before = (mhe._s, mhe._P, mhe.t)
        a, b = ekf.step(row[0], row[1:]), mhe.step(row[0], row[1:])
        assert a == b or (math.isnan(a.nis) and math.isnan(b.nis) and (a.t, a.status) == (b.t, b.status))
        statuses.add(a.status)
        if b.status is StepStatus.UPDATED:                      # the arrival kept: the prior at the frame
            s, P = TIME_UPDATES[method](mhe, before[0], before[1], b.t - before[2])
            t, *_, s_kept, P_kept = mhe._frames[-1]
            assert t == b.t and np.array_equal(s_kept, s) and np.array_equal(P_kept, P)
        if ekf.initialised:
            assert np.array_equal(ekf.mean, mhe.mean) and np.array_equal(ekf.covariance, mhe.covariance)
    assert StepStatus.REJECTED in statuses and mhe.solutions == 0


def test_the_window_restarts_after_a_reinitialisation():
    """A burst of outliers makes the filter re-initialise mid-flight (here twice: the first new
    track is itself fitted to outliers). The MHE must not solve across
    it: its window starts again and its next solution comes a full window later. Bug caught: a window
    that keeps the old track's frames and arrival prior (the solve would mix two tracks and pull
    the new estimate back to the lost one)."""
    rng = np.random.default_rng(11)
    frames = NOISY.frames(true_flight(THROW, 1.0), 0.0, 0.5, rng)
    frames[40:45, 1] += 0.5
    mhe = FlightMHE(config(), window=10)
    for row in frames:
        r = mhe.step(row[0], row[1:])
        if r.status is StepStatus.REINITIALISED:
            assert len(mhe._frames) == 0
            before = mhe.solutions
            seen = 0
        elif r.status is StepStatus.UPDATED and mhe.reinitialisations:
            seen += 1
            assert mhe.solutions == before + max(0, seen - 9)
    assert mhe.reinitialisations >= 1


@pytest.mark.parametrize("kw, message", [
    ({"window": 1}, r"FlightMHE.window = 1: must be an integer >= 2"),
    ({"iterations": 0}, r"FlightMHE.iterations = 0: must be an integer >= 1"),
])
def test_bad_arguments_name_the_field(kw, message):
    with pytest.raises(EstimationError, match=message):
        FlightMHE(config(), **kw)
