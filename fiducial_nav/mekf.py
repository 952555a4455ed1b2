"""Multiplicative extended Kalman filter of the target's pose relative to the camera.

State (the thesis' section 3.5): position ``p`` and velocity ``v`` of the target's origin in the
camera frame, attitude ``R`` (target to camera; also as the quaternion ``q``, scalar first) and
angular rate ``w`` (target frame). The filter keeps ``R`` itself and a 12-dimensional error state
``dx = [dp, dv, dtheta, dw]`` with ``R_true = R exp([dtheta]x)``, a 3-parameter attitude error in
the target frame, so the covariance never sees the quaternion's unit-norm constraint.

Process: constant velocity and constant rate driven by white acceleration and angular
acceleration of spectral densities ``accel_psd`` (m²/s³) and ``angacc_psd`` (rad²/s³), the
exact discretisation of that double integrator over ``dt``. Measurement: a pose from exterior
orientation, residual ``[p_meas - p, log(Rᵀ R_meas)]`` with covariance ``diag(pos_sigma²,
att_sigma²)``. Update in Joseph form, symmetrised; then the **reset**: the error state is folded
into ``p, v, R, w`` and the covariance mapped through the reset Jacobian
``G = diag(I, I, I - [dtheta/2]x, I)``. **Gating**: the normalised innovation squared
``NIS = yᵀ S⁻¹ y`` (χ² with 6 degrees of freedom when the filter is consistent) above the
``gate_probability`` quantile rejects the measurement (predict only); after
``max_rejections`` rejections in a row the filter restarts from the next measurement, since it
has then lost the target rather than met an outlier. Missing frames: predict only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fiducial_nav.so3 import exp_so3, is_rotation, log_so3, skew  # noqa: F401 - part of this module's API
from hpec.kernels._checks import real_array


def check_rotation(R, name: str = "R") -> np.ndarray:
    """``R`` as a float64 3x3 rotation matrix (finite, orthonormal to 1e-6, det +1);
    TypeError / ValueError naming ``name`` otherwise."""
    Rm = real_array(name, R)
    if Rm.shape != (3, 3) or not np.isfinite(Rm).all():
        raise ValueError(f"{name} must be a finite 3x3 rotation matrix, got shape {Rm.shape}")
    if not is_rotation(Rm):
        raise ValueError(f"{name} must be a rotation matrix (orthonormal to 1e-6, det +1)")
    return Rm


def quaternion_from_matrix(R) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of a rotation matrix."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(check_rotation(R)).as_quat()
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


@dataclass(frozen=True)
class MEKFParams:
    """Noise model and gating. Defaults suit a target a metre or two away, filmed at 10 Hz."""

    accel_psd: float = 1e-4
    angacc_psd: float = 1e-4
    pos_sigma: float = 0.002
    att_sigma: float = math.radians(0.3)
    init_vel_sigma: float = 0.1
    init_rate_sigma: float = 0.2
    gate_probability: float = 0.9999
    max_rejections: int = 10

    def __post_init__(self):
        for n in ("accel_psd", "angacc_psd", "pos_sigma", "att_sigma", "init_vel_sigma", "init_rate_sigma"):
            v = getattr(self, n)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{n} must be a positive finite number, got {v!r}")
        if not 0 < self.gate_probability < 1:
            raise ValueError(f"gate_probability must be in (0, 1), got {self.gate_probability}")
        if not isinstance(self.max_rejections, int) or self.max_rejections < 1:
            raise ValueError(f"max_rejections must be a positive integer, got {self.max_rejections!r}")

    @property
    def gate(self) -> float:
        from scipy.stats import chi2

        return float(chi2.ppf(self.gate_probability, 6))


@dataclass
class UpdateResult:
    status: str  # "initialised", "accepted", "rejected", "restarted", "no_measurement"
    nis: float = float("nan")  # normalised innovation squared (χ², 6 dof)

    @property
    def mahalanobis(self) -> float:
        return math.sqrt(self.nis) if math.isfinite(self.nis) else self.nis


class MEKF:
    """See the module docstring. ``step(dt, measurement)`` is the per-frame call."""

    BACKENDS = ("numpy", "warp")

    def __init__(self, params: MEKFParams | None = None, *, backend: str = "numpy"):
        """``backend="warp"``: each :meth:`step` of an initialised filter as one compiled kernel on
        the CPU (:mod:`fiducial_nav._mekf_warp`), the same states to rounding."""
        if backend not in self.BACKENDS:
            raise ValueError(f"MEKF backend must be one of {', '.join(self.BACKENDS)}, got {backend!r}")
        self.params = params or MEKFParams()
        self.backend = backend
        self._gate = self.params.gate
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.R = np.eye(3)
        self.w = np.zeros(3)
        self.P = np.eye(12)
        self.initialised = False
        self.rejections = 0
        sp, sa = self.params.pos_sigma, self.params.att_sigma
        self.Rm = np.diag([sp**2] * 3 + [sa**2] * 3)
        self.H = np.zeros((6, 12))
        self.H[:3, :3] = np.eye(3)
        self.H[3:, 6:9] = np.eye(3)
        self._measured = np.flatnonzero(self.H.any(axis=0))  # H selects these error states (p, dtheta)
        self._Q = (None, None)  # (dt, Q): a tracker's dt seldom changes
        self._plan = None
        if backend == "warp":
            from fiducial_nav import _mekf_warp
            from hpec import backends

            self._plan = _mekf_warp.StepPlan(backends.get_runtime("warp", "cpu"), np.diag(self.Rm).copy())

    @property
    def q(self) -> np.ndarray:
        return quaternion_from_matrix(self.R)

    @property
    def sigma(self) -> np.ndarray:
        """Standard deviations of the 12 error states."""
        return np.sqrt(np.diag(self.P))

    def initialise(self, R, t) -> None:
        """Start the filter at pose (R, t) (a rotation and a finite 3-vector), at rest."""
        Rm, tm = self._check_measurement(R, t, "the initial pose")
        pr = self.params
        self.p, self.R = tm.copy(), Rm.copy()
        self.v, self.w = np.zeros(3), np.zeros(3)
        self.P = np.diag([pr.pos_sigma**2] * 3 + [pr.init_vel_sigma**2] * 3 + [pr.att_sigma**2] * 3
                         + [pr.init_rate_sigma**2] * 3)
        self.initialised, self.rejections = True, 0

    def transition(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(F, Q) of the error state over ``dt``."""
        F = np.eye(12)
        I3 = np.eye(3)
        F[0:3, 3:6] = I3 * dt
        F[6:9, 6:9] = exp_so3(-self.w * dt)
        F[6:9, 9:12] = I3 * dt
        return F, self._process_noise(dt)

    def _process_noise(self, dt: float) -> np.ndarray:
        if self._Q[0] != dt:
            I3 = np.eye(3)
            Q = np.zeros((12, 12))
            for i, q in ((0, self.params.accel_psd), (6, self.params.angacc_psd)):
                Q[i : i + 3, i : i + 3] = I3 * q * dt**3 / 3
                Q[i : i + 3, i + 3 : i + 6] = Q[i + 3 : i + 6, i : i + 3] = I3 * q * dt**2 / 2
                Q[i + 3 : i + 6, i + 3 : i + 6] = I3 * q * dt
            Q.flags.writeable = False
            self._Q = (dt, Q)
        return self._Q[1]

    @staticmethod
    def _check_dt(dt) -> None:
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) or dt <= 0:
            raise ValueError(f"dt must be a positive finite number of seconds, got {dt!r}")

    def predict(self, dt: float) -> None:
        self._check_dt(dt)
        if not self.initialised:
            return
        F, Q = self.transition(dt)
        self.p = self.p + self.v * dt
        self.R = self.R @ exp_so3(self.w * dt)
        self.P = F @ self.P @ F.T + Q
        self.P = (self.P + self.P.T) / 2

    @staticmethod
    def _check_measurement(R_meas, t_meas, what: str = "a measurement"):
        Rm_ = real_array("R", R_meas)
        tm = real_array("t", t_meas).reshape(-1)
        if Rm_.shape != (3, 3) or tm.shape != (3,):
            raise ValueError(f"{what} is a 3x3 rotation and a 3-vector, got {Rm_.shape} and {tm.shape}")
        if not (np.isfinite(Rm_).all() and np.isfinite(tm).all()):
            raise ValueError(f"{what} must be finite (no NaN or inf)")
        if not is_rotation(Rm_):
            raise ValueError(f"R of {what} must be a rotation matrix (orthonormal to 1e-6, det +1)")
        return Rm_, tm

    def _gate_result(self, nis: float, Rm_, tm) -> UpdateResult | None:
        """The result of a gated-out measurement (counted; a restart after too many), or None
        when it passes the gate (the rejection count then starts again)."""
        if nis > self._gate:
            self.rejections += 1
            if self.rejections >= self.params.max_rejections:
                self.initialise(Rm_, tm)
                return UpdateResult("restarted", nis)
            return UpdateResult("rejected", nis)
        self.rejections = 0
        return None

    def update(self, R_meas, t_meas) -> UpdateResult:
        Rm_, tm = self._check_measurement(R_meas, t_meas)
        if not self.initialised:
            self.initialise(Rm_, tm)
            return UpdateResult("initialised")
        y = np.concatenate([tm - self.p, log_so3(self.R.T @ Rm_)])
        # H only selects states: H P Hᵀ, P Hᵀ and K H by indexing (the same numbers as the products)
        idx = self._measured
        PHt = self.P[:, idx]
        S = PHt[idx] + self.Rm
        Si = np.linalg.inv(S)
        nis = float(y @ Si @ y)
        gated = self._gate_result(nis, Rm_, tm)
        if gated is not None:
            return gated
        K = PHt @ Si
        dx = K @ y
        A = np.eye(12)
        A[:, idx] -= K
        P = A @ self.P @ A.T + K @ self.Rm @ K.T
        # reset: fold the error into the state, map the covariance through the reset Jacobian
        self.p = self.p + dx[0:3]
        self.v = self.v + dx[3:6]
        self.R = self.R @ exp_so3(dx[6:9])
        self.w = self.w + dx[9:12]
        G = np.eye(12)
        G[6:9, 6:9] = np.eye(3) - skew(dx[6:9] / 2)
        P = G @ P @ G.T
        self.P = (P + P.T) / 2
        return UpdateResult("accepted", nis)

    def step(self, dt: float, measurement=None) -> UpdateResult:
        """Predict over ``dt`` (when initialised) and update with ``measurement`` = (R, t) or None."""
        if self._plan is None or not self.initialised:
            self.predict(dt)
            if measurement is None:
                return UpdateResult("no_measurement")
            return self.update(*measurement)
        from fiducial_nav._mekf_warp import STATE, unpack

        self._check_dt(dt)
        meas = None if measurement is None else self._check_measurement(*measurement)
        o = self._plan.run(self.p, self.v, self.R, self.w, self.P, self._process_noise(float(dt)), float(dt), meas)
        self.p, self.v, self.R, self.w, self.P = unpack(o, 0)  # predicted
        if meas is None:
            return UpdateResult("no_measurement")
        nis = float(o[STATE])
        gated = self._gate_result(nis, *meas)
        if gated is not None:
            return gated
        self.p, self.v, self.R, self.w, self.P = unpack(o, STATE + 1)
        return UpdateResult("accepted", nis)

    def error_state(self, R_true, p_true, v_true, w_true) -> np.ndarray:
        """The 12-vector by which the truth differs from the estimate (for NEES)."""
        return np.concatenate([np.asarray(p_true) - self.p, np.asarray(v_true) - self.v,
                               log_so3(self.R.T @ np.asarray(R_true)), np.asarray(w_true) - self.w])


def sample_trajectory(steps: int, dt: float, params: MEKFParams, rng, *, p0=(0.0, 0.0, 1.5), v0=(0.0, 0.0, 0.0),
                      R0=None, w0=(0.0, 0.0, 0.0)):
    """A truth trajectory drawn from the filter's own process model (exact discretisation),
    for consistency tests: lists of (R, p, v, w), ``steps + 1`` long."""
    p, v, w = (np.array(x, np.float64) for x in (p0, v0, w0))
    R = np.eye(3) if R0 is None else np.array(R0, np.float64)
    out = [(R.copy(), p.copy(), v.copy(), w.copy())]
    I3 = np.eye(3)
    for _ in range(steps):
        for q, (a, b) in ((params.accel_psd, "pv"), (params.angacc_psd, "Rw")):
            C = np.block([[I3 * q * dt**3 / 3, I3 * q * dt**2 / 2], [I3 * q * dt**2 / 2, I3 * q * dt]])
            n = rng.multivariate_normal(np.zeros(6), C)
            if a == "p":
                p, v = p + v * dt + n[:3], v + n[3:]
            else:
                # integrate the attitude with the mean rate over the step plus its noise
                R, w = R @ exp_so3(w * dt + n[:3]), w + n[3:]
        out.append((R.copy(), p.copy(), v.copy(), w.copy()))
    return out


def noisy_measurement(R, p, params: MEKFParams, rng):
    """(R_meas, t_meas) with the filter's measurement noise."""
    return R @ exp_so3(rng.normal(0, params.att_sigma, 3)), p + rng.normal(0, params.pos_sigma, 3)
