"""The augmented Immersion-and-Invariance velocity observer of the paper (Eq. 3), n + 2 states.

For one robot with measured coordinates y = q (rad) and applied torque u = tau + tau_he (N m):

    xh    = xi + kx(r, sh) y                                   (Eq. 3, line 1)
    xi'   = f - kx xh - kx' y                                  (Eq. 3, line 2)
    r'    = -kr/2 (r - cr) + kr/(4 lam1) c^2 |st| r            (Eq. 3, line 3)
    sh'   = Proj(sh, 2 (xh . f + ks st))                       (Eq. 3, line 4)

with f = M^-1(y) (-C(y, xh) xh - g(y) + u) (one ABA call), sigma = ||xh||^2, st = sigma - sh,
kx = (2/kr + kr/4 (3 lam2 + c^2 sh) + alpha k r^2 / 4) / lam1,
ks = kr/16 (c^4 r^2 / lam1^2 + 4 kx^2 ||xh||^2 r^2 + 2),
kx' = (2 alpha k r r' + kr c^2 sh') / (4 lam1).
The state is (xi, r, sh): n + 2 numbers. It is stored as (xh, r, sh), the same state under the
change of variables xh = xi + kx y, because the discrete update is exact in xh.

Discrete time. With the paper's constants kx ~ 500 /s and ks reaches 1e5..1e6 /s: explicit Euler
at 1 kHz diverges. :meth:`AugmentedIIObserver.step` freezes f and the gains over the sample and
solves each linear part exactly: y between samples is the parabola through both samples with the
model's acceleration f, so xh - qdot decays like exp(-kx s); sigma moves linearly between its
end values, so st relaxes to its quasi-steady value at rate 2 ks; r's equation, linear in r, is
solved with the exact mean of |st|; inside the projection band sh is advanced semi-implicitly and
never below -eps. This is first order in dt, keeps r >= cr and sh >= -eps exactly, and is stable
for any dt.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from numba import njit

from ..bounds import Bounds
from ..errors import IiobsError
from .base import check_dt, check_vector
from ..robot import Robot

# Layout of the packed parameter vector handed to the compiled kernel.
_LAM1, _LAM2, _C, _CR, _KR, _EPS, _ALPHA, _K, _KXMAX = range(9)


@njit(cache=True)
def gain_kx(r: float, sh: float, p: np.ndarray) -> float:
    """kx(r, sh) of Eq. 3 (1/s), capped at p[_KXMAX] (infinite unless a cap was asked for)."""
    kx = (
        2.0 / p[_KR]
        + p[_KR] / 4.0 * (3.0 * p[_LAM2] + p[_C] ** 2 * sh)
        + p[_ALPHA] * p[_K] * r * r / 4.0
    ) / p[_LAM1]
    return min(kx, p[_KXMAX])


@njit(cache=True)
def gain_ks(sigma: float, r: float, kx: float, p: np.ndarray) -> float:
    """k_sigma(xh, r, sh) of Eq. 3 (1/s), with sigma = ||xh||^2."""
    return p[_KR] / 16.0 * (
        p[_C] ** 4 * r * r / p[_LAM1] ** 2 + 4.0 * kx * kx * sigma * r * r + 2.0
    )


@njit(cache=True)
def projection(sh: float, theta: float, eps: float) -> float:
    """Proj_sh(theta) of Eq. 3: keeps sh >= -eps."""
    if sh > 0.0 or theta >= 0.0:
        return theta
    return (1.0 - min(1.0, -sh / eps)) * theta


@njit(cache=True)
def _phi(rate: float, dt: float) -> float:
    """(1 - exp(-rate dt)) / rate, which is dt as rate -> 0."""
    x = rate * dt
    if abs(x) < 1e-12:
        return dt
    return -math.expm1(-x) / rate


@njit(cache=True)
def _mean_abs_relaxing(start: float, end: float, rate: float, dt: float) -> float:
    """Mean over [0, dt] of |end + (start - end) exp(-rate s)|, crossing zero at most once."""
    a = start - end
    kappa = rate
    if a == 0.0 or end * start >= 0.0:
        return abs(end + a * _phi(kappa, dt) / dt)
    # opposite signs: zero at s* with exp(-kappa s*) = -end / a (in (0, 1) here)
    s_star = math.log(-a / end) / kappa
    if s_star >= dt:
        return abs(end + a * _phi(kappa, dt) / dt)
    first = end * s_star + (a + end) / kappa
    second = end * (dt - s_star) - (end + a * math.exp(-kappa * dt)) / kappa
    return (abs(first) + abs(second)) / dt


@njit(cache=True)
def _xh_update(xh: float, y: float, y_prev: float, f: float, e: float, dt: float) -> float:
    mean_qdot = (y - y_prev) / dt
    half = 0.5 * f * dt
    return mean_qdot + half + e * (xh - mean_qdot + half)


_VEC = "float64[::1]"


# Compiled eagerly for contiguous float64 vectors only: anything else raises TypeError at the
# call, and step() then validates (and converts) on its slow path.
@njit(f"int64({_VEC}, {_VEC}, {_VEC}, {_VEC}, {_VEC}, float64, {_VEC})", cache=True)
def _advance(z, y_prev, y, u, f, dt, p) -> int:
    """One sample of Eq. 3 on z = (xh, r, sh) in place; y_prev <- y. Returns 0; or, leaving z
    untouched, 1 if y or u is not finite, 2 if f is not, 3 if r or sh would overflow,
    4 if y or u has the wrong size, 5 if dt is not a positive finite number."""
    n = y_prev.shape[0]
    if y.shape[0] != n or u.shape[0] != n or f.shape[0] != n:
        return 4
    if not (dt > 0.0 and math.isfinite(dt)):
        return 5
    for i in range(n):
        if not (math.isfinite(y[i]) and math.isfinite(u[i])):
            return 1
        if not math.isfinite(f[i]):
            return 2
    r = z[n]
    sh = z[n + 1]
    kx = gain_kx(r, sh, p)
    # xh' = f + kx (qdot - xh). Between samples y is taken as the parabola through y_prev and y
    # with the model's acceleration f: qdot(s) = (y - y_prev)/dt + f (s - dt/2). Then xh - qdot
    # decays exactly like exp(-kx s), so xh+ = qdot(dt) + exp(-kx dt) (xh - qdot(0)): stable
    # for any kx dt, and for large kx dt the finite difference advanced by the model to the
    # sample time, (y - y_prev)/dt + f dt/2. First pass: sigma at both ends, nothing written.
    e = math.exp(-kx * dt)
    sigma = 0.0
    sigma_new = 0.0
    xf = 0.0
    for i in range(n):
        sigma += z[i] * z[i]
        xf += z[i] * f[i]
        xh_new = _xh_update(z[i], y[i], y_prev[i], f[i], e, dt)
        sigma_new += xh_new * xh_new
    st = sigma - sh
    # sh' = 2 xh.f + 2 ks (sigma - sh), with sigma = ||xh||^2 moving linearly over the sample:
    # st' = sigma' - 2 xh.f - 2 ks st relaxes (stiffly, rate 2 ks) to st_inf, exactly.
    ks = gain_ks(sigma, r, kx, p)
    theta = 2.0 * (xf + ks * st)
    st_inf = ((sigma_new - sigma) / dt - 2.0 * xf) / (2.0 * ks)
    # r' = -(kr/2 - a) r + kr cr / 2 with a = kr c^2 |st| / (4 lam1), |st| at its exact mean over
    # the sample. Linear in r, solved exactly, and written so that r+ - cr is a sum of
    # non-negative terms.
    a = p[_KR] * p[_C] ** 2 * _mean_abs_relaxing(st, st_inf, 2.0 * ks, dt) / (4.0 * p[_LAM1])
    rate_r = p[_KR] / 2.0 - a
    r_new = p[_CR] + (r - p[_CR]) * math.exp(-rate_r * dt) + p[_CR] * a * _phi(rate_r, dt)
    sh_new = -1.0
    if sh > 0.0 or theta >= 0.0:
        sh_new = sigma_new - (st_inf + (st - st_inf) * math.exp(-2.0 * ks * dt))
    if sh_new < 0.0 and theta < 0.0:
        # Projection band [-eps, 0]: sh' = (1 + sh/eps) theta(sh), theta decreasing in sh.
        eps = p[_EPS]
        sb = min(sh, 0.0)
        w = 1.0 + sb / eps
        theta_b = 2.0 * (xf + ks * (sigma - sb))
        implicit = (sb + dt * w * 2.0 * (xf + ks * sigma)) / (1.0 + 2.0 * ks * dt * w)
        # With theta frozen the band ODE is exact and stays above -eps; the true theta only
        # rises as sh falls, so the true sh lies above this floor.
        floor = -eps + (sb + eps) * math.exp(theta_b * dt / eps)
        sh_new = max(implicit, floor)
    if not (math.isfinite(r_new) and math.isfinite(sh_new) and math.isfinite(sigma_new)):
        return 3
    for i in range(n):
        z[i] = _xh_update(z[i], y[i], y_prev[i], f[i], e, dt)
        y_prev[i] = y[i]
    z[n] = r_new
    z[n + 1] = sh_new
    return 0


def failure_message(code: int, y: np.ndarray, z: np.ndarray, p: np.ndarray, dt: float) -> str:
    """What a non-zero code of :func:`_advance` means, at the state (z, y) it left untouched."""
    n = y.shape[0]
    if code == 2:
        return (f"observer: f = M^-1(-C xh - g + u) is not finite at y = {y.tolist()}, "
                f"xh = {z[:n].tolist()}")
    r, sh = float(z[n]), float(z[n + 1])
    return (f"observer diverged: r or sigma_hat overflows this step (r = {r:.3g}, "
            f"sigma_hat = {sh:.3g}, kx = {gain_kx(r, sh, p):.3g}, dt = {dt})")


def _identity(q: np.ndarray) -> np.ndarray:
    return q


class AugmentedIIObserver:
    """The paper's n + 2 state velocity observer (Eq. 3) for one robot.

    Parameters are the paper's, defaults its Section V values: ``cr`` (r's floor), ``kr``
    (convergence rate: Vo decays like exp(-kr t / 2)), ``eps`` (projection band, in (0, 1)),
    ``alpha`` and ``k`` (the controller's Eq. 14 factor and damping gain, which enter kx).
    ``kx_max`` caps kx (1/s): beyond the paper, off (None) by default, for slow control rates.

    Beyond the paper, both off by default (Eq. 3 unchanged when off):

    - ``bandwidth_hz``: kx = 2 pi bandwidth_hz (the cap kx_max = 2 pi bandwidth_hz, which on
      real arms always binds: the paper's kx is 1e4 to 1e6 /s). The estimate is then the
      finite difference low-passed at that bandwidth with the model's acceleration f fed
      forward, so it does not lag as a plain low-pass does. r >= cr and sigma_hat >= -eps are
      kept (they do not depend on kx), but kx below the paper's Eq. 3 value voids its proof.
    - ``disturbance_hz``: n more states, a lumped joint torque d_hat (model error, friction, an
      unknown payload) added to u in f, driven like a momentum-based disturbance observer by
      the observer's own correction: d_hat' = w_d M(y) kx (qdot - xh), w_d = 2 pi
      disturbance_hz. Over a sample the integral of kx (qdot - xh) is exactly
      xh+ - xh - f dt, so d_hat+ = d_hat + w_d M(y) (xh+ - xh - f dt): computable from y alone.
      With f's error M^-1 (d - d_hat) and kx >> w_d, d - d_hat decays like exp(-w_d t).
      With an exact model the correction is zero up to discretisation error, and so is d_hat.
    """

    name = "observer"

    def __init__(
        self,
        robot: Robot,
        bounds: Bounds,
        cr: float = 1.0,
        kr: float = 5.0,
        eps: float = 0.1,
        alpha: float = 4.0,
        k: float = 20.0,
        kx_max: float | None = None,
        bandwidth_hz: float | None = None,
        disturbance_hz: float | None = None,
    ) -> None:
        if not isinstance(bounds, Bounds):
            raise IiobsError(f"bounds must be an iiobs.Bounds, got {type(bounds).__name__}")
        checks = {
            "cr": (cr, cr > 0, "> 0"),
            "kr": (kr, kr > 0, "> 0"),
            "eps": (eps, 0 < eps < 1, "in (0, 1)"),
            "alpha": (alpha, alpha > 1, "> 1 (paper Eq. 6)"),
            "k": (k, k > 0, "> 0"),
            "kx_max": (kx_max, kx_max is None or kx_max > 0, "> 0 or None"),
            "bandwidth_hz": (bandwidth_hz, bandwidth_hz is None or bandwidth_hz > 0,
                             "> 0 (Hz) or None"),
            "disturbance_hz": (disturbance_hz, disturbance_hz is None or disturbance_hz > 0,
                               "> 0 (Hz) or None"),
        }
        for name, (value, ok, rule) in checks.items():
            if not ok or (value is not None and not math.isfinite(value)):
                raise IiobsError(f"observer parameter {name} must be {rule}, got {value!r}")
        self.robot = robot
        self.bounds = bounds
        self.nv = n = robot.nv
        self.cr, self.kr, self.eps, self.alpha, self.k = cr, kr, eps, alpha, k
        if bandwidth_hz is not None:
            if kx_max is not None:
                raise IiobsError("observer: give kx_max or bandwidth_hz, not both")
            kx_max = 2 * math.pi * bandwidth_hz
        self.kx_max, self.bandwidth_hz, self.disturbance_hz = kx_max, bandwidth_hz, disturbance_hz
        self._wd = 0.0 if disturbance_hz is None else 2 * math.pi * disturbance_hz
        #: the lumped torque disturbance estimate (N m); stays zero when the option is off
        self._d = np.zeros(n)
        self._xh_prev = np.zeros(n)
        self._p = np.array(
            [bounds.lam1, bounds.lam2, bounds.c, cr, kr, eps, alpha, k,
             math.inf if kx_max is None else kx_max]
        )
        #: The n + 2 observer states, stored as (xh, r, sh); see the module docstring.
        self._z = np.zeros(n + 2)
        self._y = np.zeros(n)
        self._xh = self._z[:n]
        self._xh_view = self._z[:n].view()
        self._xh_view.flags.writeable = False
        self._model, self._data = robot.model, robot.data
        # Pinocchio's configuration of the last sample; the identity when nq == nv.
        self._cfg = robot.configuration if robot.nq != robot.nv else _identity
        self.reset(np.zeros(n))

    # ---- state -------------------------------------------------------------------------
    def reset(self, y0, xh0=None, r0: float = 2.0, sh0: float | None = None) -> None:
        """Start from y0 with xh(0) = xh0 (default 0), r(0) = r0, sh(0) = sh0 (default ||xh0||^2).

        Equivalently xi(0) = xh0 - kx(r0, sh0) y0, the paper's xi0 = xh0 when y0 = 0.
        """
        n = self.nv
        y0 = check_vector("y0", y0, n)
        xh0 = np.zeros(n) if xh0 is None else check_vector("xh0", xh0, n)
        if not (math.isfinite(r0) and r0 >= self.cr):
            raise IiobsError(f"r0 must be >= cr = {self.cr} (r's invariant set), got {r0!r}")
        sh0 = float(xh0 @ xh0) if sh0 is None else sh0
        if not (math.isfinite(sh0) and sh0 >= -self.eps):
            raise IiobsError(f"sh0 must be >= -eps = {-self.eps}, got {sh0!r}")
        self._z[:n] = xh0
        self._z[n] = r0
        self._z[n + 1] = sh0
        self._y[:] = y0
        self._d[:] = 0.0

    @property
    def n_states(self) -> int:
        """n + 2: xi (n), r and sigma_hat; n more with the disturbance estimate."""
        return self._z.shape[0] + (self.nv if self._wd else 0)

    @property
    def disturbance(self) -> np.ndarray:
        """The lumped joint torque disturbance estimate d_hat (N m); zero when off."""
        return self._d.copy()

    @property
    def xh(self) -> np.ndarray:
        """Velocity estimate (rad/s): a read-only view, updated in place by each step."""
        return self._xh_view

    @property
    def r(self) -> float:
        """Dynamic scaling factor r >= cr."""
        return float(self._z[self.nv])

    @property
    def sigma_hat(self) -> float:
        """Estimate of sigma = ||xh||^2 ((rad/s)^2), kept >= -eps by the projection."""
        return float(self._z[self.nv + 1])

    @property
    def kx(self) -> float:
        """kx(r, sh) (1/s)."""
        return gain_kx(self.r, self.sigma_hat, self._p)

    @property
    def ks(self) -> float:
        """k_sigma(xh, r, sh) (1/s)."""
        return gain_ks(float(self._xh @ self._xh), self.r, self.kx, self._p)

    @property
    def xi(self) -> np.ndarray:
        """xi = xh - kx y, the paper's observer state."""
        return self._xh - self.kx * self._y

    @property
    def state(self) -> np.ndarray:
        """(xi, r, sigma_hat): the n + 2 states of Eq. 3."""
        return np.concatenate([self.xi, self._z[self.nv :]])

    # ---- dynamics ----------------------------------------------------------------------
    def _f(self, y: np.ndarray, xh: np.ndarray, u: np.ndarray) -> np.ndarray:
        return pin.aba(self._model, self._data, self._cfg(y), xh, u)

    def derivative(self, y, u, state=None) -> np.ndarray:
        """d/dt of (xi, r, sigma_hat), Eq. 3 in continuous time, at ``state`` (default: own).

        Needs no velocity: y enters through xh = xi + kx y. For tests and ODE solvers.
        """
        n, p = self.nv, self._p
        y = check_vector("y", y, n)
        u = check_vector("u", u, n)
        s = self.state if state is None else check_vector("state", state, n + 2)
        xi, r, sh = s[:n], s[n], s[n + 1]
        kx = gain_kx(r, sh, p)
        xh = xi + kx * y
        f = self._f(y, xh, u)
        sigma = float(xh @ xh)
        st = sigma - sh
        rdot = -self.kr / 2 * (r - self.cr) + self.kr / (4 * p[_LAM1]) * p[_C] ** 2 * abs(st) * r
        ks = gain_ks(sigma, r, kx, p)
        shdot = projection(sh, 2.0 * (xh @ f + ks * st), self.eps)
        kxdot = (2 * self.alpha * self.k * r * rdot + self.kr * p[_C] ** 2 * shdot) / (4 * p[_LAM1])
        if kx >= p[_KXMAX]:
            kxdot = 0.0
        xidot = f - kx * xh - kxdot * y
        return np.concatenate([xidot, [rdot, shdot]])

    def step(self, y, u, dt, x_true=None) -> np.ndarray:
        """Advance one sample: ``y`` measured at the new time (rad), ``u`` the total torque
        held over the interval (N m), ``dt`` (s). Returns the new estimate xh (rad/s).

        The fast path is one ABA call and one compiled update; inputs that are not contiguous
        float64 vectors of size nv go through validation first.
        """
        if self._wd:
            return self._step_with_disturbance(y, u, dt)
        try:
            f = pin.aba(self._model, self._data, self._cfg(self._y), self._xh, u)
            code = _advance(self._z, self._y, y, u, f, dt, self._p)
        except (TypeError, ValueError):
            dt = check_dt(dt)
            y = np.ascontiguousarray(check_vector("y", y, self.nv))
            u = np.ascontiguousarray(check_vector("u", u, self.nv))
            f = pin.aba(self._model, self._data, self._cfg(self._y), self._xh, u)
            code = _advance(self._z, self._y, y, u, f, dt, self._p)
        if code:
            self._fail(code, y, u, dt)
        return self._xh_view

    def _step_with_disturbance(self, y, u, dt) -> np.ndarray:
        dt = check_dt(dt)
        y = np.ascontiguousarray(check_vector("y", y, self.nv))
        u = np.ascontiguousarray(check_vector("u", u, self.nv))
        M = self.robot.mass_matrix(self._y)  # at the sample where f is evaluated
        f = pin.aba(self._model, self._data, self._cfg(self._y), self._xh, u + self._d)
        self._xh_prev[:] = self._xh
        code = _advance(self._z, self._y, y, u, f, dt, self._p)
        if code:
            self._fail(code, y, u, dt)
        f *= dt
        np.subtract(self._xh, self._xh_prev, out=self._xh_prev)
        self._xh_prev -= f
        self._d += self._wd * (M @ self._xh_prev)
        return self._xh_view

    def _fail(self, code: int, y, u, dt) -> None:
        check_dt(dt)
        check_vector("y", y, self.nv)
        check_vector("u", u, self.nv)
        raise IiobsError(failure_message(code, self._y, self._z, self._p, dt))

    # ---- the compiled loop's view of the state (iiobs.lockstep) --------------------------
    def compiled_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(packed parameters, (xh, r, sh), last y) for the compiled loop, or None when the
        disturbance extension is on (which it does not run)."""
        if self._wd:
            return None
        return self._p, self._z, self._y

    def restore_state(self, z: np.ndarray, y: np.ndarray) -> None:
        """Take back the state the compiled loop ended with."""
        self._z[:] = z
        self._y[:] = y

    # ---- analysis ----------------------------------------------------------------------
    def estimation_error(self, x_true) -> np.ndarray:
        """x - xh (rad/s)."""
        return check_vector("x_true", x_true, self.nv) - self._xh

    def lyapunov(self, x_true, mass_matrix: np.ndarray | None = None) -> float:
        """This robot's term of the paper's Vo: 1/4 (2 eta^T M eta + 2 (r - cr)^2 + st^2),
        eta = (x - xh)/r, st = ||xh||^2 - sh (proof of Eq. 13). ``mass_matrix``: M at the
        last measured y, if the caller has it."""
        eta = self.estimation_error(x_true) / self.r
        st = float(self._xh @ self._xh) - self.sigma_hat
        M = self.robot.mass_matrix(self._y) if mass_matrix is None else mass_matrix
        return 0.25 * (2.0 * float(eta @ M @ eta) + 2.0 * (self.r - self.cr) ** 2 + st * st)
