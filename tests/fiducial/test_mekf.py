"""MEKF consistency (NEES over Monte Carlo runs), outlier gating, dropout recovery, bad input."""

import math

import numpy as np
import pytest
from scipy.stats import chi2

from fiducial_nav.mekf import MEKF, MEKFParams, exp_so3, log_so3, noisy_measurement, quaternion_from_matrix, sample_trajectory

DT = 0.1


def test_so3_maps_round_trip(rng):
    for _ in range(50):
        w = rng.normal(size=3)
        w *= rng.uniform(0, 3.1) / np.linalg.norm(w)  # the principal log: angle below pi
        assert np.allclose(log_so3(exp_so3(w)), w, atol=1e-9)
    w = np.array([0.0, 0.0, math.pi - 1e-8])
    assert np.allclose(np.abs(log_so3(exp_so3(w))), np.abs(w), atol=1e-6)


def _run(rng, params, steps=100, outlier_at=None, dropout=None):
    truth = sample_trajectory(steps, DT, params, rng, v0=rng.normal(0, 0.02, 3), w0=rng.normal(0, 0.05, 3))
    f = MEKF(params)
    nees, statuses, nis = [], [], []
    for k, (R, p, v, w) in enumerate(truth):
        meas = noisy_measurement(R, p, params, rng)
        if k == outlier_at:
            meas = (meas[0], meas[1] + np.array([0.1, 0.0, 0.0]))  # a 10 cm jump in x
        if dropout and dropout[0] <= k < dropout[1]:
            meas = None
        r = f.update(*meas) if k == 0 else f.step(DT, meas)
        statuses.append(r.status)
        nis.append(r.nis)
        e = f.error_state(R, p, v, w)
        nees.append(float(e @ np.linalg.solve(f.P, e)))
    return np.array(nees), statuses, np.array(nis), f, truth


def test_nees_inside_the_95_percent_band_over_100_runs():
    rng = np.random.default_rng(7)
    params = MEKFParams()
    runs, steps = 100, 100
    nees = np.array([_run(rng, params, steps)[0] for _ in range(runs)])  # (runs, steps + 1)
    mean = nees[:, 1:].mean(axis=0)
    lo, hi = chi2.ppf([0.025, 0.975], 12 * runs) / runs
    inside = np.mean((mean > lo) & (mean < hi))
    assert inside >= 0.85, inside  # 95 % expected; the band is for each step on its own
    # over all steps at once: the time-averaged NEES is 12 within its own (much narrower) band
    n = runs * steps
    assert chi2.ppf(0.0005, 12 * n) / n < nees[:, 1:].mean() < chi2.ppf(0.9995, 12 * n) / n


def test_ten_centimetre_outlier_rejected_in_every_run():
    rng = np.random.default_rng(8)
    params = MEKFParams()
    k = 60
    for _ in range(100):
        _, statuses, nis, f, _ = _run(rng, params, steps=80, outlier_at=k)
        assert statuses[k] == "rejected", (statuses[k], nis[k])
        assert math.sqrt(nis[k]) > 10  # Mahalanobis distance of the jump: tens of sigma
        assert statuses.count("rejected") <= 2  # the gate (p = 0.9999) hardly touches good frames
        assert statuses[k + 1] == "accepted"


def test_recovers_after_a_one_second_dropout():
    rng = np.random.default_rng(9)
    params = MEKFParams()
    for _ in range(20):
        nees, statuses, _, f, truth = _run(rng, params, steps=80, dropout=(40, 50))
        assert statuses[40:50] == ["no_measurement"] * 10
        assert statuses[50] == "accepted"  # the first frame back passes the grown gate
        assert np.all(nees[55:] < chi2.ppf(0.9999, 12))
        R, p = truth[-1][:2]
        assert np.linalg.norm(f.p - p) < 5 * params.pos_sigma


def test_lost_target_restarts_the_filter():
    params = MEKFParams(max_rejections=3)
    f = MEKF(params)
    f.update(np.eye(3), [0, 0, 1.0])
    for _ in range(10):
        f.step(DT, (np.eye(3), [0, 0, 1.0]))
    results = [f.step(DT, (np.eye(3), [0.5, 0, 1.0])).status for _ in range(3)]
    assert results == ["rejected", "rejected", "restarted"]
    assert np.allclose(f.p, [0.5, 0, 1.0])


def test_covariance_stays_symmetric_positive_definite(rng):
    params = MEKFParams()
    _, _, _, f, _ = _run(rng, params, steps=200)
    assert np.array_equal(f.P, f.P.T)
    assert np.linalg.eigvalsh(f.P).min() > 0


@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan"), float("inf"), True, "0.1"])
def test_bad_dt(dt):
    f = MEKF()
    with pytest.raises(ValueError, match="dt must be a positive finite"):
        f.predict(dt)


def test_bad_measurements_leave_the_state_alone():
    f = MEKF()
    f.update(np.eye(3), [0, 0, 1.0])
    before = (f.p.copy(), f.R.copy(), f.P.copy())
    for R, t, msg in ((np.eye(3), [np.nan, 0, 1], "finite"), (np.full((3, 3), np.inf), [0, 0, 1], "finite"),
                      (np.eye(3), [0, 1], "3x3 rotation and a 3-vector"), (2 * np.eye(3), [0, 0, 1], "rotation"),
                      (np.diag([1.0, 1.0, -1.0]), [0, 0, 1], "rotation")):
        with pytest.raises(ValueError, match=msg):
            f.update(R, t)
    assert all(np.array_equal(a, b) for a, b in zip(before, (f.p, f.R, f.P)))


def test_bad_initial_pose_and_rotations():
    f = MEKF()
    for R, t, err, msg in ((np.eye(3), [np.nan, 0, 1], ValueError, "initial pose must be finite"),
                           (3 * np.eye(3), [0, 0, 1], ValueError, "rotation matrix"),
                           (np.eye(3), [0, 1], ValueError, "3x3 rotation and a 3-vector"),
                           (np.eye(3).astype(complex), [0, 0, 1], TypeError, "real numbers")):
        with pytest.raises(err, match=msg):
            f.initialise(R, t)
    assert not f.initialised
    with pytest.raises(ValueError, match="rotation matrix"):
        quaternion_from_matrix(2 * np.eye(3))


@pytest.mark.parametrize("kw, msg", [({"pos_sigma": 0}, "pos_sigma"), ({"accel_psd": float("nan")}, "accel_psd"),
                                     ({"gate_probability": 1.0}, "gate_probability"),
                                     ({"max_rejections": 0}, "max_rejections")])
def test_bad_params(kw, msg):
    with pytest.raises(ValueError, match=msg):
        MEKFParams(**kw)


def test_compiled_step_agrees_with_numpy(warp_target):
    """MEKF(backend="warp") against numpy through accepted, rejected (a 10 cm outlier), missing
    and restarted steps: the same statuses, states to rounding."""
    if warp_target.is_cuda:
        pytest.skip("the compiled MEKF step runs on the CPU only")
    rng = np.random.default_rng(3)
    R, t = exp_so3([0.1, 0.2, 0.3]), np.array([0.1, 0.0, 1.0])
    meas = [(exp_so3(rng.normal(0, 0.002, 3)) @ R, t + rng.normal(0, 0.002, 3)) for _ in range(120)]
    meas[30] = (R, t + np.array([0.1, 0.0, 0.0]))
    meas[40:45] = [None] * 5
    meas[60:75] = [(R, t + np.array([0.3, 0.0, 0.0]))] * 15  # lost: rejections, then a restart
    a, b = MEKF(), MEKF(backend="warp")
    a.update(R, t), b.update(R, t)
    statuses = set()
    for m in meas:
        ra, rb = a.step(0.1, m), b.step(0.1, m)
        assert ra.status == rb.status
        statuses.add(ra.status)
        if np.isfinite(ra.nis):
            assert rb.nis == pytest.approx(ra.nis, rel=1e-9)
        for x, y in ((a.p, b.p), (a.v, b.v), (a.R, b.R), (a.w, b.w)):
            np.testing.assert_allclose(y, x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(b.P, a.P, rtol=1e-9, atol=1e-18)
    assert statuses == {"accepted", "rejected", "no_measurement", "restarted"}
    with pytest.raises(ValueError, match="dt"):
        b.step(0.0, meas[0])
    with pytest.raises(ValueError, match="finite"):
        b.step(0.1, (R, np.array([np.nan, 0, 1.0])))
    with pytest.raises(ValueError, match="MEKF backend"):
        MEKF(backend="taichi")
