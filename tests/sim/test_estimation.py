"""Tests of the flight EKF (bat_opt.sim.estimation; Sec. V, Algorithm 1 lines 2-3).

The truth is the simulated world's: flights with quadratic drag (bat_opt.model.drag) integrated
by solve_ivp (DOP853, rtol 1e-11), seen by bat_opt.sim.world's Camera. The filter's model is
checked against bat_opt.model.drag's flight_derivative / flight_jacobian / propagate, its
Jacobian against finite differences, its statistics against the chi-square distribution (scipy,
outside the filter). Every random draw is seeded. Tolerances are stated where used: round-off
allowances, or what the issue asks of the filter (1e-4 m and 1e-3 m/s on a noiseless flight).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from scipy.stats import chi2

from conftest import random_throws
from bat_opt.model import drag as W
from bat_opt.sim import world
from bat_opt.sim.estimation import (ConvergenceThreshold, EKFConfig, EstimationError, FlightEKF,
                                StepStatus, chi2_quantile, flight_step, wrap_angle)
from bat_opt.model.drag import drag_acceleration as _drag

BALL = W.Drag.sphere(0.02)          # the Sec. V ping-pong ball: r = 20 mm, 2.7 g
M_BALL = 0.0027
K_BALL = BALL.k(M_BALL)             # 0.132 1/m
DT = 1.0 / world.CAMERA_RATE
#: a hand throw "from more than 3 meters away" (Sec. V), spinning like Fig. 7's polygon
THROW = (3.2, 0.8, -6.0, 3.0, 0.3, 12.0)
NOISY = world.Camera(sigma_position=2e-3, sigma_angle=0.03)
PERFECT = world.Camera(sigma_position=0.0, sigma_angle=0.0)


def flight(state0=THROW):
    return W.DragFlight(state0, M_BALL, BALL)


def noisy_filter(**kw):
    """The filter told NOISY's sigmas."""
    return FlightEKF(EKFConfig(drag=K_BALL, sigma_position=NOISY.sigma_position,
                               sigma_angle=NOISY.sigma_angle, **kw))


def run(ekf, frames):
    """Feed (t, x, y, angle) rows to ekf; return the StepResults."""
    return [ekf.step(f[0], f[1:]) for f in frames]


def angle_error(e):
    e = np.array(e, dtype=float)
    e[..., 4] = wrap_angle(e[..., 4])
    return e




# --- the model -------------------------------------------------------------------------------

def test_drag_kernel_is_worlds_model():
    s = np.random.default_rng(0).normal(scale=4.0, size=(500, 6))
    s[0, 2:4] = 0.0  # at rest: D = 0
    ax, ay, (d11, d12, d22) = _drag(s[:, 2], s[:, 3], K_BALL, 9.81, np.sqrt, True)
    f = W.flight_derivative(s, K_BALL, 9.81)
    J = W.flight_jacobian(s, K_BALL)
    # round-off: |a| ~ k |v|^2 ~ 10 m/s^2
    np.testing.assert_allclose(np.stack([ax, ay], -1), f[:, 2:4], rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(np.stack([d11, d12, d12, d22], -1),
                               J[:, 2:4, 2:4].reshape(-1, 4), rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("dt, n", [(DT, 1), (0.05, 3), (-DT, 1)])
def test_flight_step_is_worlds_rk4(dt, n):
    got, _ = flight_step(np.array(THROW), dt, K_BALL, max_step=0.02)
    want = W.propagate(np.array(THROW), dt / n, n, M_BALL, BALL)[-1]
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13)


def test_flight_step_accuracy_against_the_truth():
    """max_step = 0.02 s: the filter's prediction over 0.5 s is 2e-8 m off solve_ivp."""
    got, _ = flight_step(np.array(THROW), 0.5, K_BALL, max_step=0.02)
    want = flight().states(0.5)
    assert np.max(np.abs(got - want)) < 1e-7


@pytest.mark.parametrize("state, dt", [(THROW, DT), (THROW, 0.07),
                                       ((0.5, 0.2, 0.3, -0.2, 2.0, -4.0), DT),
                                       ((0.0, 0.0, 1e-7, 0.0, 0.0, 0.0), DT)])
def test_discrete_jacobian_matches_finite_differences(state, dt):
    s = np.array(state, dtype=float)
    _, F = flight_step(s, dt, K_BALL)
    eps = 1e-6
    def f(x):
        return flight_step(x, dt, K_BALL)[0]
    Fn = np.column_stack([(f(s + eps * e) - f(s - eps * e)) / (2 * eps) for e in np.eye(6)])
    # central differences: truncation ~ eps^2 |f'''| and round-off ~ 1e-16 / eps = 1e-10
    np.testing.assert_allclose(F, Fn, rtol=0, atol=1e-8)


def test_wrap_angle_is_half_open():
    a = np.array([np.pi, -np.pi, 3 * np.pi, -3 * np.pi, 0.1, 2 * np.pi + 0.1, -0.1 - 4 * np.pi])
    np.testing.assert_allclose(wrap_angle(a), [np.pi, np.pi, np.pi, np.pi, 0.1, 0.1, -0.1],
                               atol=1e-12)
    w = wrap_angle(np.linspace(-20, 20, 1001))
    assert np.all((w > -np.pi) & (w <= np.pi))


@pytest.mark.parametrize("p", [0.6, 0.9, 0.99, 0.999, 0.9999])
def test_chi2_quantile_matches_scipy(p):
    for dof in range(1, 61):
        assert chi2_quantile(p, dof) == pytest.approx(chi2.ppf(p, dof), rel=1e-9)


# --- convergence -----------------------------------------------------------------------------

def test_noiseless_flight_converges_to_the_truth():
    """A perfect camera, a filter told the default 2 mm / 0.02 rad: after 20 frames the issue's
    1e-4 m and 1e-3 m/s, and the covariance shrinks."""
    fl = flight()
    frames = PERFECT.frames(fl, 0.0, 0.4, np.random.default_rng(1))
    truth = fl.states(frames[:, 0])
    ekf = FlightEKF(EKFConfig(drag=K_BALL))
    traces = []
    for i, f in enumerate(frames):
        r = ekf.step(f[0], f[1:])
        if i < 3:
            assert r.status is StepStatus.BUFFERING and not ekf.initialised
        else:
            assert r.status is (StepStatus.INITIALISED if i == 3 else StepStatus.UPDATED)
            traces.append(np.trace(ekf.covariance[:4, :4]))
            if i >= 20:
                e = angle_error(ekf.mean - truth[i])
                assert np.max(np.abs(e[:2])) < 1e-4 and np.max(np.abs(e[2:4])) < 1e-3
                assert abs(e[4]) < 1e-4 and abs(e[5]) < 1e-3
    assert traces[17] < 0.05 * traces[0] and traces[-1] < traces[17]
    assert ekf.converged()


def test_noiseless_camera_and_noiseless_filter():
    """sigma = 0 told to the filter (floored at 1e-6): the estimate is the truth to ~1e-7."""
    fl = flight()
    frames = PERFECT.frames(fl, 0.0, 0.2, np.random.default_rng(1))
    ekf = FlightEKF(EKFConfig(drag=K_BALL, sigma_position=0.0, sigma_angle=0.0, q_accel=0.0,
                              q_alpha=0.0))
    run(ekf, frames)
    e = angle_error(ekf.mean - fl.states(frames[-1, 0]))
    assert np.max(np.abs(e)) < 1e-6
    assert np.all(np.linalg.eigvalsh(ekf.covariance) > 0)


def test_noisy_flights_are_consistent():
    """120 seeded throws, 2 mm / 0.03 rad, process noise ~0 as the truth has none: the NEES
    averaged over the runs lies within its two-sided 99.5 % chi-square bounds at frames 6, 12,
    24 and 44 (a few frames apart: consecutive frames' NEES are strongly correlated), >= 99 %
    of the errors are within 3 sigma, the errors shrink, and the covariance is symmetric
    positive definite after every frame."""
    rng = np.random.default_rng(2024)
    n_runs, n_frames, checkpoints = 120, 45, [6, 12, 24, 44]
    nees = np.full((n_runs, n_frames), np.nan)
    err = np.full((n_runs, n_frames, 6), np.nan)
    inside = []
    for r, s0 in enumerate(random_throws(rng, n_runs)):
        fl = W.DragFlight(s0, M_BALL, BALL)
        frames = NOISY.frames(fl, 0.0, (n_frames - 1) * DT, rng)
        truth = fl.states(frames[:, 0])
        ekf = FlightEKF(EKFConfig(drag=K_BALL, sigma_position=2e-3, sigma_angle=0.03,
                                  q_accel=1e-8, q_alpha=1e-8))
        for i, f in enumerate(frames):
            ekf.step(f[0], f[1:])
            if not ekf.initialised:
                continue
            P = ekf.covariance
            assert np.array_equal(P, P.T)
            assert np.linalg.eigvalsh(P)[0] > 0
            e = angle_error(ekf.mean - truth[i])
            err[r, i] = e
            nees[r, i] = e @ np.linalg.solve(P, e)
            inside.append(np.abs(e) <= 3 * np.sqrt(np.diag(P)))
    assert np.all(np.isfinite(nees[:, checkpoints]))
    lo, hi = chi2.ppf([0.0025, 0.9975], 6 * n_runs) / n_runs
    mean_nees = nees[:, checkpoints].mean(axis=0)
    assert np.all((mean_nees > lo) & (mean_nees < hi)), (lo, hi, mean_nees)
    assert np.mean(inside) >= 0.99
    rms = np.sqrt(np.nanmean(err[:, 3:] ** 2, axis=0))   # (frames from 3, 6)
    assert np.all(rms[-1] < 0.5 * rms[0])


def test_default_process_noise_is_conservative_and_converges_in_about_14_frames():
    """The default q (1e-3 m^2/s^3, 1e-2 rad^2/s^3) over-states the error of a truth without
    process noise after 45 frames (mean NEES 3.6 of 6 here: below even the 99.5 % lower bound
    of a consistent filter, 5.0, and far from over-confident) and meets the default
    ConvergenceThreshold at frames 13-15 (index 12-14), the documented ~14 frames."""
    rng = np.random.default_rng(7)
    n_runs, n_frames = 40, 45
    first, nees = [], []
    for s0 in random_throws(rng, n_runs):
        fl = W.DragFlight(s0, M_BALL, BALL)
        frames = world.Camera().frames(fl, 0.0, (n_frames - 1) * DT, rng)
        truth = fl.states(frames[:, 0])
        ekf = FlightEKF(EKFConfig(drag=K_BALL))
        c = None
        for i, f in enumerate(frames):
            ekf.step(f[0], f[1:])
            if c is None and ekf.converged():
                c = i
        first.append(c)
        e = angle_error(ekf.mean - truth[-1])
        nees.append(e @ np.linalg.solve(ekf.covariance, e))
    lo = chi2.ppf(0.005, 6 * n_runs) / n_runs
    assert 2.0 < np.mean(nees) < lo
    assert set(first) <= {12, 13, 14}


def test_convergence_criterion_uses_the_thresholds():
    fl = flight()
    frames = NOISY.frames(fl, 0.0, 0.3, np.random.default_rng(3))
    ekf = noisy_filter()
    assert not ekf.converged()
    run(ekf, frames[:4])
    assert ekf.initialised and not ekf.converged()   # velocity std ~0.13 m/s after 4 frames
    run(ekf, frames[4:])
    assert ekf.converged()
    assert not ekf.converged(ConvergenceThreshold(velocity_std=1e-3))
    assert not ekf.converged(ConvergenceThreshold(omega_std=1e-3))
    # a filter that does not measure the angle ignores the angular thresholds
    ball = FlightEKF(EKFConfig(drag=K_BALL, measure_angle=False))
    run(ball, frames)
    assert ball.std[4] > 1.0 and ball.converged()


# --- robustness ------------------------------------------------------------------------------

def test_dropped_frames_predict_only():
    fl = flight()
    cam = world.Camera(drop_probability=0.3)
    frames = cam.frames(fl, 0.0, 0.4, np.random.default_rng(4))
    frames[0, 1:] = np.nan           # the very first frame lost too
    frames[20:30, 1:] = np.nan       # a burst of 10 (67 ms)
    ekf = FlightEKF(EKFConfig(drag=K_BALL))
    stds = {}
    for i, f in enumerate(frames):
        r = ekf.step(f[0], f[1:])
        if np.isnan(f[1]):
            assert r.status in (StepStatus.PREDICTED, StepStatus.BUFFERING) and math.isnan(r.nis)
        if ekf.initialised:
            stds[i] = ekf.std
            assert np.linalg.eigvalsh(ekf.covariance)[0] > 0
    assert np.all(stds[29][:4] > stds[19][:4])     # uncertainty grows through the gap
    e = angle_error(ekf.mean - fl.states(frames[-1, 0]))
    assert np.all(np.abs(e) < 3 * ekf.std) and ekf.converged()
    assert ekf.step(frames[-1, 0] + DT, None).status is StepStatus.PREDICTED


def test_nan_angle_alone_updates_the_position():
    fl = flight()
    frames = NOISY.frames(fl, 0.0, 0.2, np.random.default_rng(5))
    ekf = noisy_filter()
    run(ekf, frames[:20])
    before = ekf.std
    r = ekf.step(frames[20, 0], (frames[20, 1], frames[20, 2], np.nan))
    assert r.status is StepStatus.UPDATED and r.dof == 2
    assert ekf.std[0] < before[0] and ekf.std[4] > before[4]


def test_a_single_1m_jump_is_rejected_like_a_dropped_frame():
    fl = flight()
    frames = NOISY.frames(fl, 0.0, 0.3, np.random.default_rng(6))
    bad, dropped = frames.copy(), frames.copy()
    bad[25, 1] += 1.0
    dropped[25, 1:] = np.nan
    a, b = noisy_filter(), noisy_filter()
    ra, rb = run(a, bad), run(b, dropped)
    assert ra[25].status is StepStatus.REJECTED and ra[25].nis > 1e4
    assert [r.status for r in ra[26:]] == [StepStatus.UPDATED] * (len(frames) - 26)
    np.testing.assert_allclose(a.mean, b.mean, rtol=0, atol=1e-12)
    assert a.reinitialisations == 0


def test_a_lost_track_reinitialises_and_recovers():
    """From frame 25 on the camera sees the object 1 m further (a tracker that jumped to another
    object, or equally a filter that diverged from the truth): after reinit_after = 4 rejected,
    mutually consistent frames the filter re-initialises from them and follows the new track."""
    fl = flight()
    frames = NOISY.frames(fl, 0.0, 0.4, np.random.default_rng(8))
    frames[25:, 1] += 1.0
    ekf = noisy_filter()
    res = run(ekf, frames)
    assert [r.status for r in res[25:29]] == [StepStatus.REJECTED] * 3 + [StepStatus.REINITIALISED]
    assert all(r.status is StepStatus.UPDATED for r in res[29:])
    assert ekf.reinitialisations == 1
    e = angle_error(ekf.mean - (fl.states(frames[-1, 0]) + [1.0, 0, 0, 0, 0, 0]))
    assert np.all(np.abs(e) < 3 * ekf.std) and ekf.converged()


def test_a_burst_of_junk_frames_does_not_capture_the_filter():
    fl = flight()
    rng = np.random.default_rng(9)
    frames = NOISY.frames(fl, 0.0, 0.3, rng)
    frames[20:26, 1:3] = rng.uniform(-2, 2, size=(6, 2))   # 6 frames of unrelated detections
    ekf = noisy_filter()
    res = run(ekf, frames)
    assert [r.status for r in res[20:26]] == [StepStatus.REJECTED] * 6
    assert all(r.status is StepStatus.UPDATED for r in res[26:]) and ekf.reinitialisations == 0
    assert np.all(np.abs(angle_error(ekf.mean - fl.states(frames[-1, 0]))) < 3 * ekf.std)


@pytest.mark.parametrize("breakage", ["nan", "indefinite"])
def test_a_broken_covariance_reinitialises_from_recent_frames(breakage):
    fl = flight()
    frames = NOISY.frames(fl, 0.0, 0.3, np.random.default_rng(10))
    ekf = noisy_filter()
    run(ekf, frames[:30])
    if breakage == "nan":
        ekf._P[0, 0] = np.nan                   # white box: what a numerical accident would do
    else:
        ekf._P[2, 2] = ekf._P[3, 3] = -1.0
    r = ekf.step(frames[30, 0], frames[30, 1:])
    assert r.status is StepStatus.REINITIALISED and ekf.reinitialisations == 1
    run(ekf, frames[31:])
    assert np.all(np.isfinite(ekf.covariance)) and np.linalg.eigvalsh(ekf.covariance)[0] > 0
    assert np.all(np.abs(angle_error(ekf.mean - fl.states(frames[-1, 0]))) < 3 * ekf.std)


def test_out_of_order_frames_are_ignored():
    fl = flight()
    frames = NOISY.frames(fl, 0.0, 0.1, np.random.default_rng(11))
    ekf = noisy_filter()
    run(ekf, frames)
    s = ekf.mean
    assert ekf.step(frames[5, 0], frames[5, 1:]).status is StepStatus.OUT_OF_ORDER
    np.testing.assert_array_equal(ekf.mean, s)


def test_angle_measured_wrapped_is_tracked_through_pi():
    """Spin 25 rad/s: the camera's angle jumps from pi to -pi four times a second; no frame is
    rejected and omega converges."""
    fl = flight((3.2, 0.8, -6.0, 3.0, 3.0, 25.0))
    frames = NOISY.frames(fl, 0.0, 0.4, np.random.default_rng(12))
    assert np.any(np.abs(np.diff(frames[:, 3])) > np.pi)
    ekf = noisy_filter()
    res = run(ekf, frames)
    assert all(r.status is StepStatus.UPDATED for r in res[4:])
    e = angle_error(ekf.mean - fl.states(frames[-1, 0]))
    assert abs(e[4]) < 3 * ekf.std[4] and abs(e[5]) < 3 * ekf.std[5]


# --- prediction ------------------------------------------------------------------------------

def test_predict_agrees_with_the_truth_for_a_converged_noiseless_filter():
    fl = flight()
    frames = PERFECT.frames(fl, 0.0, 0.2, np.random.default_rng(13))
    ekf = FlightEKF(EKFConfig(drag=K_BALL))
    run(ekf, frames)
    assert ekf.converged()
    times = ekf.t + np.linspace(0.0, 0.5, 37)
    mean, cov = ekf.predict(times)
    e = angle_error(mean - fl.states(times))
    # the noiseless accuracy, held over the whole 0.5 s horizon
    assert np.max(np.abs(e[:, :2])) < 1e-4 and np.max(np.abs(e[:, 2:4])) < 1e-3
    assert np.max(np.abs(e[:, 4:])) < 1e-3
    assert cov.shape == (37, 6, 6) and np.all(np.linalg.eigvalsh(cov)[:, 0] > 0)
    assert np.all(np.diff(cov[:, 0, 0]) > 0)                  # uncertainty grows with the horizon
    # scalar = vector element; means without covariance are the same
    m1, c1 = ekf.predict(times[20])
    np.testing.assert_allclose(m1, mean[20], rtol=0, atol=1e-12)
    np.testing.assert_allclose(c1, cov[20], rtol=1e-9, atol=1e-18)
    m2, c2 = ekf.predict(times, covariance=False)
    assert c2 is None
    np.testing.assert_allclose(m2, mean, rtol=0, atol=1e-12)


@pytest.mark.parametrize("drag, mean_tol, cov_tol", [(None, 1e-12, 1e-12), (BALL, 1e-8, 1e-2)])
def test_predict_matches_stepping_through_dropped_frames(drag, mean_tol, cov_tol):
    """predict(t + 10 frames) against 10 dropped frames. Without drag both are exact (RK4 and
    the white-acceleration Q integrate a constant-acceleration flight exactly). With drag: RK4
    steps of 0.02 s vs 1/150 s differ by 2e-9 m, and Q over 0.02 s neglects the drag that
    three Q over 1/150 s see between them, ~2 k |v| 0.02 s = 3 % of the Q part of the velocity
    covariance (half of it here): compared scaled to correlations, below 1e-2."""
    fl = W.DragFlight(THROW, M_BALL, drag)
    frames = NOISY.frames(fl, 0.0, 0.2, np.random.default_rng(14))
    ekf = noisy_filter() if drag else FlightEKF(EKFConfig(drag=0.0, sigma_angle=0.03))
    run(ekf, frames)
    mean, cov = ekf.predict(ekf.t + 10 * DT)
    for i in range(1, 11):
        assert ekf.step(frames[-1, 0] + i * DT, None).status is StepStatus.PREDICTED
    np.testing.assert_allclose(mean, ekf.mean, rtol=0, atol=mean_tol)
    d = np.sqrt(np.diag(cov))
    assert np.max(np.abs(cov - ekf.covariance) / np.outer(d, d)) < cov_tol


def test_predict_refuses_the_past_and_the_uninitialised():
    ekf = noisy_filter()
    with pytest.raises(EstimationError, match="not initialised"):
        ekf.predict(0.1)
    run(ekf, NOISY.frames(flight(), 0.0, 0.1, np.random.default_rng(15)))
    with pytest.raises(EstimationError, match=r"t_future = 0.0: must be >= the filter's time"):
        ekf.predict(np.array([0.0, 0.2]))


# --- configuration ---------------------------------------------------------------------------

@pytest.mark.parametrize("field, value, message", [
    ("drag", -0.1, r"EKFConfig.drag = -0.1: must be >= 0"),
    ("sigma_position", math.nan, r"EKFConfig.sigma_position = nan"),
    ("init_frames", 2, r"EKFConfig.init_frames = 2: must be an integer >= 3"),
    ("gate_probability", 1.0, r"EKFConfig.gate_probability = 1.0: must be in \(0.5, 1\)"),
    ("max_step", 0.0, r"EKFConfig.max_step = 0.0: must be > 0 s"),
])
def test_config_errors_name_the_field(field, value, message):
    kwargs = {"drag": K_BALL, field: value}
    with pytest.raises(EstimationError, match=message):
        EKFConfig(**kwargs)


def test_config_for_problem_takes_worlds_drag_and_camera():
    from bat_opt import default_problem

    p = default_problem()
    cam = world.Camera(sigma_position=3e-3, sigma_angle=0.05)
    c = EKFConfig.for_problem(p, cam, q_accel=2e-3)
    assert c.drag == pytest.approx(W.drag_for(p.object.shape, p.object.mass).k(p.object.mass))
    assert (c.sigma_position, c.sigma_angle, c.q_accel, c.g) == (3e-3, 0.05, 2e-3, p.model.gravity)
    assert c.measure_angle == (p.object.shape != "circle")
    assert EKFConfig.for_problem(p, drag=None).drag == 0.0


# --- the chi-square tests: the gate and the initial fit, at their boundaries ----------------------

@pytest.mark.parametrize("measured, dof", [((0, 1, 4), 3), ((0, 1), 2), ((4,), 1)])
def test_the_nis_gate_is_the_chi_square_quantile_of_the_measured_dimension(measured, dof):
    """A converged filter gets, one frame later, an innovation crafted to lie 1 % inside and 1 %
    outside scipy's chi-square 0.999 quantile for the dimension measured (x, y and the angle: 3;
    the angle lost: 2; the position lost: 1), along a fixed direction; S = H P H^T + R from the
    filter's own predicted covariance and the camera's sigmas. Inside it is an update with that
    NIS, outside a rejection. The neighbouring quantiles differ by 13 % or more (dof 2: 13.8,
    3: 16.3, 4: 18.5), so 1 % separates them. Bug caught: the gate's degrees of freedom off by
    one (a 3-dof frame gated at 13.8 or 18.5), the gate of the position used for the angle."""
    fl = flight()
    frames = NOISY.frames(fl, 0.0, 0.2, np.random.default_rng(12))
    ekf = noisy_filter()
    run(ekf, frames)
    assert ekf.converged()
    t = float(frames[-1, 0]) + DT
    mean, P = ekf.predict(t)
    idx = list(measured)
    R = np.diag([NOISY.sigma_position ** 2] * 4 + [NOISY.sigma_angle ** 2, 0.0])
    S = P[np.ix_(idx, idx)] + R[np.ix_(idx, idx)]
    u = np.array([1.0, -0.6, 0.8])[: len(idx)]
    unit_nis = float(u @ np.linalg.solve(S, u))
    gate = chi2.ppf(0.999, dof)
    for factor, want in ((0.99, StepStatus.UPDATED), (1.01, StepStatus.REJECTED)):
        y = u * math.sqrt(factor * gate / unit_nis)
        z = np.full(3, np.nan)
        for j, i in enumerate(idx):
            z[{0: 0, 1: 1, 4: 2}[i]] = mean[i] + y[j]
        f = copy.deepcopy(ekf)
        r = f.step(t, z)
        assert r.status is want and r.dof == dof, (factor, r)
        assert r.nis == pytest.approx(factor * gate, rel=1e-6)


def test_the_initial_fit_is_tested_with_its_own_degrees_of_freedom():
    """Four frames of a drag-free throw (the fit's model exact: residual 0) with a residual
    crafted orthogonal to the fit's columns [1, tau] on x: its chi-square is c^2 |w|^2 / sigma^2
    exactly, and the fit has 2 n - 4 + (n - 2) = 6 degrees of freedom (x and y: 2 parameters
    each; the angle: 2). Placed 1 % below scipy's 0.999 quantile of chi2(6) (22.46) the frames
    initialise the filter, 1 % above they do not (chi2(5): 20.5, chi2(7): 24.3). Bug caught: the
    fit's degrees of freedom miscounted (a parameter or a measured component off by one), the
    fit's chi-square scaled by the wrong sigma."""
    cfg = EKFConfig(drag=0.0, sigma_position=2e-3, sigma_angle=0.03)
    s0 = np.array([3.2, 0.8, -6.0, 3.0, 0.3, 12.0])
    t = np.arange(4) * DT
    tau = t - t[-1]
    x = s0[0] + s0[2] * t
    y = s0[1] + s0[3] * t - 0.5 * cfg.g * t * t
    a = s0[4] + s0[5] * t
    w = tau ** 2 - np.polyval(np.polyfit(tau, tau ** 2, 1), tau)       # orthogonal to 1 and tau
    assert abs(w.sum()) < 1e-15 and abs(w @ tau) < 1e-15
    gate = chi2.ppf(0.999, 6)
    for factor, want in ((0.99, True), (1.01, False)):
        c = math.sqrt(factor * gate) * cfg.sigma_position / math.sqrt(w @ w)
        ekf = FlightEKF(copy.copy(cfg))
        for k in range(4):
            ekf.step(t[k], (x[k] + c * w[k], y[k], a[k]))
        assert ekf.initialised is want, factor


def test_convergence_takes_the_worst_direction_and_compares_stds_with_stds():
    """The criterion on covariances set directly (a camera with independent axis noise never
    makes strongly correlated ones), against the 20 mm/s and 0.3 rad/s defaults: velocity
    variances 2.5e-4 on each axis (16 mm/s) uncorrelated pass, correlated 0.9 they do not (the
    worst direction's variance 1.9 x 2.5e-4: 22 mm/s), while 1.5e-4 correlated 0.9 (17 mm/s) passes;
    a spin variance of 0.15 (0.39 rad/s) fails, though 0.15 < 0.3, and 0.08 (0.28 rad/s) passes.
    Bug caught: the worst direction replaced by the larger axis variance (a correlated estimate
    passed as converged), a variance compared with a standard deviation."""
    fl = flight()
    ekf = noisy_filter()
    run(ekf, NOISY.frames(fl, 0.0, 0.3, np.random.default_rng(3)))
    assert ekf.converged()
    P0 = ekf.covariance
    for var, rho, want in ((1.5e-4, 0.9, True), (2.5e-4, 0.9, False), (2.5e-4, 0.0, True)):
        P = P0.copy()
        P[2, 2] = P[3, 3] = var
        P[2, 3] = P[3, 2] = rho * var
        ekf._P = P                                    # noqa: SLF001 (the state, set for the test)
        assert ekf.converged() is want, (var, rho)
    P = P0.copy()
    P[5, 5] = 0.15
    ekf._P = P                                        # noqa: SLF001
    assert not ekf.converged()
    P[5, 5] = 0.08
    ekf._P = P                                        # noqa: SLF001
    assert ekf.converged()


# --- the throw's drag factor as a state (issue 21): ekf and ukf time updates ---------------------

def _flow(state4, dt, k, g=W.GRAVITY):
    """(x, y, vx, vy) after dt [s] of the drag flight with constant k, by solve_ivp (DOP853,
    rtol 1e-12), written here from the equations: the reference the filter's RK4 is not."""
    from scipy.integrate import solve_ivp

    def rhs(_, y):
        s = math.hypot(y[2], y[3])
        return [y[2], y[3], -k * s * y[2], -g - k * s * y[3]]

    return solve_ivp(rhs, (0.0, dt), list(state4), method="DOP853", rtol=1e-12, atol=1e-13).y[:, -1]


@pytest.mark.parametrize("dt", [DT, 0.05])
def test_drag_factor_column_of_the_jacobian_is_the_flows_derivative(dt):
    """The seventh column of the augmented map's Jacobian, d(x, y, vx, vy)/df, against central
    differences in f of the exact flow (solve_ivp, not the RK4): they agree to RK4's O(h^4)
    truncation and the differences' O(eps^2), 1e-7 here. Bug caught: a flipped sign of the drag
    factor's column (the filter would move f the wrong way on every residual), the column of k
    instead of f (a factor k = 0.132 off), a column that forgets the substeps' chain rule (dt = 0.05
    takes 3 substeps)."""
    from bat_opt.sim.estimation import flight_step_drag_factor

    s = np.array([*THROW, 1.2])
    _, F = flight_step_drag_factor(s, dt, K_BALL)
    eps = 1e-4
    ref = (_flow(THROW[:4], dt, K_BALL * (1.2 + eps)) - _flow(THROW[:4], dt, K_BALL * (1.2 - eps))) / (2 * eps)
    assert np.max(np.abs(F[:4, 6] - ref)) < 1e-7
    assert abs(F[2, 6]) > 1e-3                        # the column is not trivially small
    assert np.array_equal(F[:6, :6] != 0, flight_step(np.array(THROW), dt, K_BALL * 1.2)[1] != 0)
    assert F[6, 6] == 1.0 and not F[6, :6].any()


def _drag_filter(method, std=0.3, camera=NOISY, **kw):
    return FlightEKF(EKFConfig(drag=K_BALL, sigma_position=camera.sigma_position, sigma_angle=camera.sigma_angle,
                               drag_factor_std=std, method=method, **kw))


@pytest.mark.parametrize("method", ["ekf", "ukf"])
def test_the_drag_factor_converges_on_flights_with_a_known_factor(method):
    """Flights whose drag constant is 0.75, 1 and 1.25 times the nominal, integrated by solve_ivp
    (the world's DragFlight), seen by the noisy camera for 0.5 s: the filter, told the nominal drag
    and a prior std of 0.3, ends within 3 of its own standard deviations of the true factor on each
    of 8 throws a factor, its std below 0.05. With the process noise the truth has (none: q_accel
    1e-9), the normalised errors' mean square (NEES, 24 throws) lies within the chi-square(24)
    99.8 % interval divided by 24; with the default q_accel, which stands for unmodelled forces, it
    is below the upper end (conservative, never over-confident). Bug caught: a drag factor that does
    not enter the model (it would stay at 1 +- 0.3), a covariance that claims more certainty than
    the data give (NEES far above 1), an unscented update with wrong weights."""
    rng = np.random.default_rng(21)
    z2 = {"matched": [], "default": []}
    for factor in (0.75, 1.0, 1.25):
        for state in random_throws(rng, 8):
            truth = W.DragFlight(state, M_BALL, W.Drag.sphere(0.02, cd=W.SPHERE_CD * factor))
            frames = NOISY.frames(truth, 0.0, 0.5, rng)
            for name, kw in (("matched", {"q_accel": 1e-9}), ("default", {})):
                ekf = _drag_filter(method, **kw)
                run(ekf, frames)
                f, sd = ekf.drag_factor
                assert abs(f - factor) < 3 * sd and sd < 0.05, (name, factor, f, sd)
                z2[name].append(((f - factor) / sd) ** 2)
    n = len(z2["matched"])
    assert chi2.ppf(0.001, n) / n < np.mean(z2["matched"]) < chi2.ppf(0.999, n) / n
    assert np.mean(z2["default"]) < chi2.ppf(0.999, n) / n


def test_ekf_and_ukf_time_updates_agree_on_a_short_step():
    """On a covariance small enough that the map's second-order terms vanish (standard deviations of
    microns and microradians), the unscented transform and the linearised one agree: the means to
    1e-9 (their difference is second order in the spread), the covariances to 1e-6 of their
    entries' scale. Bug caught:
    sigma points scaled by n instead of sqrt(n + lambda), weights that do not sum to 1 (the mean
    drifts), the centre point left out of the covariance."""
    from bat_opt.sim.estimation import TIME_UPDATES

    rng = np.random.default_rng(3)
    A = rng.normal(size=(7, 7))
    D = np.diag(np.array([2e-3, 2e-3, 2e-2, 2e-2, 2e-2, 0.3, 0.1]) * 1e-3)   # small: second order negligible
    P = D @ (A @ A.T / 7 + 0.1 * np.eye(7)) @ D
    s = np.array([*THROW, 1.1])
    f = _drag_filter("ekf")
    se, Pe = TIME_UPDATES["ekf"](f, s, P, DT)
    su, Pu = TIME_UPDATES["ukf"](f, s, P, DT)
    assert np.max(np.abs(se - su)) < 1e-9
    scale = np.sqrt(np.outer(np.diag(Pe), np.diag(Pe)))
    assert np.max(np.abs(Pe - Pu) / scale) < 1e-6


def test_without_a_drag_factor_prior_the_filter_is_the_six_state_one():
    """drag_factor_std = 0 is the six-state filter of the tests above, bit for bit. Bug caught: the
    seventh state leaking into the default path, or a nominal filter that still rescales k."""
    rng = np.random.default_rng(5)
    frames = NOISY.frames(flight(), 0.0, 0.4, rng)
    a, b = noisy_filter(), _drag_filter("ekf", std=0.0)
    run(a, frames), run(b, frames)
    assert np.array_equal(a.mean, b.mean) and np.array_equal(a.covariance, b.covariance)
    assert b.drag_factor == (1.0, 0.0) and b.drag == K_BALL


@pytest.mark.parametrize("method", ["ekf", "ukf"])
def test_predicted_covariance_carries_the_drag_factors_uncertainty(method):
    """The predicted position covariance 0.4 s ahead, without process noise, against the sample
    covariance of 4000 states drawn from the filter's (7-state) estimate and each flown by
    solve_ivp-free RK4 written here (1 ms steps, k f of its own draw): they agree to the sampling
    error (7 % on a variance at n = 4000, 3 sigma), and the drag factor's share is not negligible
    (the marginal 6-state covariance flown alone is off by more). Bug caught: a prediction that
    flies the marginal covariance and drops f's correlation with the flight (robust selection
    would see too small a spread at the hit)."""
    rng = np.random.default_rng(8)
    ekf = FlightEKF(EKFConfig(drag=K_BALL, sigma_position=NOISY.sigma_position, sigma_angle=NOISY.sigma_angle,
                              drag_factor_std=0.3, method=method, q_accel=0.0, q_alpha=0.0, q_drag=0.0))
    run(ekf, NOISY.frames(flight(), 0.0, 0.12, rng))
    s, P = ekf._s.copy(), ekf._P.copy()
    X = rng.multivariate_normal(s, P, size=4000)
    h, n = 1e-3, 400
    x, y, vx, vy, f = X[:, 0], X[:, 1], X[:, 2], X[:, 3], X[:, 6]

    def acc(vx, vy):
        sp = np.hypot(vx, vy)
        return -K_BALL * f * sp * vx, -W.GRAVITY - K_BALL * f * sp * vy

    for _ in range(n):                                     # RK4, written here
        a1 = acc(vx, vy)
        v2 = (vx + h / 2 * a1[0], vy + h / 2 * a1[1]); a2 = acc(*v2)
        v3 = (vx + h / 2 * a2[0], vy + h / 2 * a2[1]); a3 = acc(*v3)
        v4 = (vx + h * a3[0], vy + h * a3[1]); a4 = acc(*v4)
        x = x + h / 6 * (vx + 2 * v2[0] + 2 * v3[0] + v4[0])
        y = y + h / 6 * (vy + 2 * v2[1] + 2 * v3[1] + v4[1])
        vx, vy = vx + h / 6 * (a1[0] + 2 * a2[0] + 2 * a3[0] + a4[0]), vy + h / 6 * (a1[1] + 2 * a2[1] + 2 * a3[1] + a4[1])
    sample = np.cov(np.stack([x, y]))
    pred = ekf.predict(ekf.t + n * h).covariance[:2, :2]
    assert np.all(np.abs(np.diag(pred) / np.diag(sample) - 1.0) < 0.07), (np.diag(pred), np.diag(sample))
    nominal = FlightEKF(EKFConfig(drag=K_BALL * s[6], q_accel=0.0, q_alpha=0.0))
    nominal._s, nominal._P, nominal._t = s[:6].copy(), P[:6, :6].copy(), ekf.t
    without = nominal.predict(ekf.t + n * h).covariance[:2, :2]
    assert np.max(np.diag(sample) / np.diag(without)) > 1.3


@pytest.mark.parametrize("field, value, message", [
    ("method", "pf", r"EKFConfig.method = 'pf': must be one of ekf, ukf, mhe"),
    ("drag_factor_std", -0.1, r"EKFConfig.drag_factor_std = -0.1: must be >= 0"),
])
def test_drag_factor_config_errors_name_the_field(field, value, message):
    with pytest.raises(EstimationError, match=message):
        EKFConfig(drag=K_BALL, **{field: value})
