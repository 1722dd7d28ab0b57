"""The teleoperation loop compiled: K runs of one master/slave pair advanced in lockstep.

:class:`~iiobs.teleop.Teleoperator` runs here whenever it can (its ``engine="auto"``): the
whole control step (estimators, delay channels, P+d torques, human and wall forces, both
plants' RK4 or semi-implicit Euler, logging) is numba code calling Pinocchio's C++ algorithms
through :mod:`iiobs.native`, in the same order and with the same arithmetic as the Python loop
of :meth:`Teleoperator.simulate`. :func:`simulate_lockstep` takes several Teleoperators of the
same pair (differing in gains, delays, human, wall, estimator knobs, initial states, realism
draws of the plant and friction) and advances them in one loop; each run's result is the one it
gets alone.

What runs here: the observer (without its disturbance extension), state feedback and the
first-order finite difference; ideal sensors and channels, with or without realism's plant
errors and friction. Anything else (joint sensors, packet channels, other estimators) runs in
the Python loop; :func:`unsupported` says why.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from . import native
from .errors import IiobsError
from .estimators import AugmentedIIObserver, FiniteDifference, TrueVelocity
from .estimators.observer import _CR, _advance, failure_message, gain_ks, gain_kx
from .friction import _torque as friction_torque
from .native import calls

# ---- packed per-side parameters --------------------------------------------------------------
# side_i[r, side, :]
_EST, _HAS_INTERACTION, _FRAME, _HAS_FRICTION = range(4)
_NSI = 4
# estimator kinds
_STATE, _OBSERVER, _FD = range(3)
# side_f[r, side, :]: the observer's packed parameters first (observer.py's layout)
_NP = 9
_FD_GAIN = 9  # the first-order filter's gain per sample; NaN: no filter
_A = 10  # human: amplitude; wall: stiffness
_B = 11  # human: offset; wall: damping
_FREQ = 12  # human: frequency (Hz)
_DIR = 13  # 3: human axis; wall normal
_POINT = 16  # 3: wall point
_STRIBECK, _SMOOTHING = 19, 20
_NSF = 21
# side_v[r, side, :, :]
_K, _VISCOUS, _COULOMB, _STICTION = range(4)
_NSV = 4
# status[r, :]: what stopped the run, at which control step, on which side, detail
_RUNNING, _ESTIMATOR_FAILED, _BLOWN_UP, _CHANNEL_BACKWARDS, _DONE = range(5)
# log layout: _Log's order (teleop.py)
_NVEC = 14  # 12 vectors + 2 torque residuals
_NSC = 15
_N3 = 4

#: Control steps per compiled call: progress and Ctrl-C are handled between calls.
CHUNK = 2000


@njit(cache=True, inline="always")
def _configure(q, qsrc, qkind, cfg):
    """Pinocchio's configuration of coordinates q: cos/sin pairs for continuous joints."""
    for i in range(cfg.shape[0]):
        kind = qkind[i]
        if kind == 0:
            cfg[i] = q[qsrc[i]]
        elif kind == 1:
            cfg[i] = math.cos(q[qsrc[i]])
        else:
            cfg[i] = math.sin(q[qsrc[i]])


@njit(cache=True, inline="always")
def _interact(side, fs, plant, frame, t, cfg, v, jac, pos, force, out):
    """Human (side 0) or wall (side 1) joint torque J^T F at (t, cfg, v) into out; sets force
    and pos (the frame's position). Teleoperator._interaction in Python."""
    calls.frame_jacobian(plant, cfg.ctypes.data, frame, jac.ctypes.data, pos.ctypes.data)
    if side == 0:
        mag = fs[_B] + fs[_A] * math.sin(2.0 * math.pi * fs[_FREQ] * t)
        for a in range(3):
            force[a] = mag * fs[_DIR + a]
    else:
        depth = 0.0
        for a in range(3):
            depth += (pos[a] - fs[_POINT + a]) * fs[_DIR + a]
        if depth <= 0.0:
            force[:] = 0.0
        else:
            vn = 0.0
            for a in range(3):
                va = 0.0
                for j in range(v.shape[0]):
                    va += jac[j, a] * v[j]
                vn += va * fs[_DIR + a]
            push = max(fs[_A] * depth + fs[_B] * vn, 0.0)
            for a in range(3):
                force[a] = -push * fs[_DIR + a]
    for j in range(v.shape[0]):
        out[j] = jac[j, 0] * force[0] + jac[j, 1] * force[1] + jac[j, 2] * force[2]


@njit(cache=True, inline="always")
def _accel(side, si, fs, sv, plant, tau, t, q, v, interaction, given, qsrc, qkind, cfg, jac,
           pos, force, total, a):
    """Plant acceleration at (t, q, v) into a; ``given``: interaction already holds the
    torque at (t, q, v)."""
    _configure(q, qsrc, qkind, cfg)
    n = v.shape[0]
    if not given:
        if si[_HAS_INTERACTION]:
            _interact(side, fs, plant, si[_FRAME], t, cfg, v, jac, pos, force, interaction)
        else:
            interaction[:] = 0.0
    for j in range(n):
        total[j] = tau[j] + interaction[j]
    if si[_HAS_FRICTION]:
        fr = friction_torque(v, sv[_VISCOUS], sv[_COULOMB], sv[_STICTION], fs[_STRIBECK],
                             fs[_SMOOTHING])
        for j in range(n):
            total[j] += fr[j]
    calls.aba(plant, cfg.ctypes.data, v.ctypes.data, total.ctypes.data, a.ctypes.data)


@njit(cache=True, inline="always")
def _advance_plant(rk4, side, si, fs, sv, plant, tau, t, q, v, h, substeps, inter0, qsrc, qkind,
                   cfg, jac, pos, force, work):
    """RK4 (rk4 = True) or semi-implicit Euler over ``substeps`` steps of h, in place on q, v;
    inter0 is the interaction torque at (t, q, v). Teleoperator._rk4 / _semi_implicit_euler."""
    n = q.shape[0]
    inter, total = work[0], work[1]
    a1, a2, a3, a4 = work[2], work[3], work[4], work[5]
    q2, v2, q3, v3, q4, v4 = work[6], work[7], work[8], work[9], work[10], work[11]
    for i in range(substeps):
        s = t + i * h
        if i == 0:
            inter[:] = inter0
        if not rk4:
            _accel(side, si, fs, sv, plant, tau, s, q, v, inter, i == 0, qsrc, qkind, cfg,
                   jac, pos, force, total, a1)
            for j in range(n):
                v[j] = v[j] + h * a1[j]
                q[j] = q[j] + h * v[j]
            continue
        half = 0.5 * h
        _accel(side, si, fs, sv, plant, tau, s, q, v, inter, i == 0, qsrc, qkind, cfg, jac,
               pos, force, total, a1)
        for j in range(n):
            q2[j] = q[j] + half * v[j]
            v2[j] = v[j] + half * a1[j]
        _accel(side, si, fs, sv, plant, tau, s + half, q2, v2, inter, False, qsrc, qkind, cfg,
               jac, pos, force, total, a2)
        for j in range(n):
            q3[j] = q[j] + half * v2[j]
            v3[j] = v[j] + half * a2[j]
        _accel(side, si, fs, sv, plant, tau, s + half, q3, v3, inter, False, qsrc, qkind, cfg,
               jac, pos, force, total, a3)
        for j in range(n):
            q4[j] = q[j] + h * v3[j]
            v4[j] = v[j] + h * a3[j]
        _accel(side, si, fs, sv, plant, tau, s + h, q4, v4, inter, False, qsrc, qkind, cfg,
               jac, pos, force, total, a4)
        sixth = h / 6.0
        for j in range(n):
            q[j] = q[j] + sixth * (v[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j])
            v[j] = v[j] + sixth * (a1[j] + 2.0 * a2[j] + 2.0 * a3[j] + a4[j])


@njit(cache=True, inline="always")
def _receive(ch_t, ch_v, ch_i, ch_last, initial, t, d, out):
    """DelayChannel.receive on a ring buffer: the signal at t - d, linearly interpolated.
    Returns False if t - d went back in time."""
    cap = ch_t.shape[0]
    tq = t - d
    if tq < ch_last[0] - 1e-12:
        return False
    ch_last[0] = tq
    head, count = ch_i[0], ch_i[1]
    while count >= 2 and ch_t[(head + 1) % cap] <= tq:
        head = (head + 1) % cap
        count -= 1
    ch_i[0], ch_i[1] = head, count
    if count == 0 or tq < ch_t[head]:
        out[:] = initial
    elif count == 1:
        out[:] = ch_v[head]
    else:
        nxt = (head + 1) % cap
        w = (tq - ch_t[head]) / (ch_t[nxt] - ch_t[head])
        for j in range(out.shape[0]):
            out[j] = ch_v[head, j] + w * (ch_v[nxt, j] - ch_v[head, j])
    return True


@njit(cache=True, inline="always")
def _send(ch_t, ch_v, ch_i, t, y):
    cap = ch_t.shape[0]
    head, count = ch_i[0], ch_i[1]
    if count == cap:  # sized for dbar / dt + 4 samples: only reached if the profile lies
        head = (head + 1) % cap
        count -= 1
    slot = (head + count) % cap
    ch_t[slot] = t
    ch_v[slot] = y
    ch_i[0], ch_i[1] = head, count + 1


@njit(cache=True, inline="always")
def _blown(x, limit):
    peak = 0.0
    for j in range(x.shape[0]):
        peak = max(peak, abs(x[j]))
        if not math.isfinite(x[j]):
            return True
    return not peak <= limit


@njit(cache=True)
def _run(k0, k1, steps, dt, h, substeps, rk4, log_every, flags, pgain, hand, side_i, side_f,
         side_v, qsrc, qkind, q, v, z, yprev, tau, umeas, inter, force, ch_t, ch_v, ch_i,
         ch_last, ch_init, delay, status, log_t, log_vec, log_sc, log_3, logged, limits):
    """Control steps k0 <= k < k1 of every running run (see Teleoperator.simulate for the
    order of operations). flags[r]: (gravity compensation, measure interaction, residual)."""
    K, _, n = q.shape
    cfg0, cfg1 = np.empty(qsrc[0].shape[0]), np.empty(qsrc[1].shape[0])
    jac = np.empty((n, 3))
    pos = np.empty((2, 3))
    work = np.empty((12, n))
    f = np.empty(n)
    g = np.empty(n)
    remote = np.empty((2, n))
    M = np.empty((n, n))
    acc = np.empty(n)
    total = np.empty(n)
    res = np.empty(n)
    for r in range(K):
        for k in range(k0, k1):
            if status[r, 0] != _RUNNING:
                break
            t = k * dt
            c = k - k0
            # 1. estimators, on the position sampled now and the torque held since the last
            if k > 0:
                for s in range(2):
                    cfg = cfg0 if s == 0 else cfg1
                    kind = side_i[r, s, _EST]
                    zs, ys, qs = z[r, s], yprev[r, s], q[r, s]
                    if kind == _STATE:
                        zs[:n] = v[r, s]
                    elif kind == _FD:
                        gain = side_f[r, s, _FD_GAIN]
                        for j in range(n):
                            raw = (qs[j] - ys[j]) / dt
                            ys[j] = qs[j]
                            if math.isnan(gain):
                                zs[j] = raw
                            else:
                                zs[j] += (raw - zs[j]) * gain
                    else:
                        _configure(ys, qsrc[s], qkind[s], cfg)
                        calls.aba(hand[r, s, 0], cfg.ctypes.data, zs.ctypes.data,
                                  umeas[r, s].ctypes.data, f.ctypes.data)
                        code = _advance(zs, ys, qs, umeas[r, s], f, dt, side_f[r, s, :_NP])
                        if code != 0:
                            status[r, 0], status[r, 1] = _ESTIMATOR_FAILED, k
                            status[r, 2], status[r, 3] = s, code
                            break
                if status[r, 0] != _RUNNING:
                    break
            # 2. channels: master -> slave (0) carries q_m, slave -> master (1) carries q_s
            for s in range(2):
                _send(ch_t[r, s], ch_v[r, s], ch_i[r, s], t, q[r, s])
            ok = True
            for s in range(2):
                # the master reads channel 1 (d_s), the slave channel 0 (d_m)
                ok = ok and _receive(ch_t[r, 1 - s], ch_v[r, 1 - s], ch_i[r, 1 - s],
                                     ch_last[r, 1 - s], ch_init[r, 1 - s], t,
                                     delay[r, 1 - s, c], remote[s])
            if not ok:
                status[r, 0], status[r, 1] = _CHANNEL_BACKWARDS, k
                break
            # 3. P+d torques (Eq. 4), then the human and wall at the control instant
            for s in range(2):
                cfg = cfg0 if s == 0 else cfg1
                _configure(q[r, s], qsrc[s], qkind[s], cfg)
                if flags[r, 0]:
                    calls.gravity(hand[r, s, 0], cfg.ctypes.data, g.ctypes.data)
                else:
                    g[:] = 0.0
                for j in range(n):
                    tau[r, s, j] = ((q[r, s, j] - remote[s, j]) * -pgain[r, j]
                                    - side_v[r, s, _K, j] * z[r, s, j] + g[j])
                if side_i[r, s, _HAS_INTERACTION]:
                    _interact(s, side_f[r, s], hand[r, s, 1], side_i[r, s, _FRAME], t, cfg,
                              v[r, s], jac, pos[s], force[r, s], inter[r, s])
                else:
                    inter[r, s] = 0.0
                for j in range(n):
                    umeas[r, s, j] = tau[r, s, j] + (inter[r, s, j] if flags[r, 1] else 0.0)
            # 4. log
            if k % log_every == 0:
                i = logged[r]
                log_t[r, i] = t
                lv, ls, l3 = log_vec[r, i], log_sc[r, i], log_3[r, i]
                contact = 0.0
                if side_i[r, 1, _HAS_INTERACTION]:
                    depth = 0.0
                    for a in range(3):
                        depth += (pos[1, a] - side_f[r, 1, _POINT + a]) * side_f[r, 1, _DIR + a]
                    contact = 1.0 if depth > 0.0 else 0.0
                ls[0] = contact
                vo = 0.0
                kinetic = 0.0
                for s in range(2):
                    cfg = cfg0 if s == 0 else cfg1
                    lv[0 + s] = q[r, s]
                    lv[2 + s] = v[r, s]
                    lv[4 + s] = z[r, s, :n]
                    lv[6 + s] = tau[r, s]
                    lv[8 + s] = q[r, s]
                    lv[10 + s] = umeas[r, s]
                    ls[1 + s] = delay[r, s, c]
                    ls[3 + s] = dt if k > 0 else 0.0
                    l3[s] = force[r, s]  # force_human, force_wall
                    _configure(q[r, s], qsrc[s], qkind[s], cfg)
                    # ee_slave (2), ee_master (3): the interaction frame, placed above
                    if side_i[r, s, _HAS_INTERACTION]:
                        l3[3 - s] = pos[s]
                    else:
                        calls.frame_position(hand[r, s, 1], cfg.ctypes.data,
                                             side_i[r, s, _FRAME], l3[3 - s].ctypes.data)
                    calls.crba(hand[r, s, 1], cfg.ctypes.data, M.ctypes.data)
                    vs = v[r, s]
                    if flags[r, 2]:
                        for j in range(n):
                            total[j] = tau[r, s, j] + inter[r, s, j]
                        if side_i[r, s, _HAS_FRICTION]:
                            fr = friction_torque(vs, side_v[r, s, _VISCOUS],
                                                 side_v[r, s, _COULOMB],
                                                 side_v[r, s, _STICTION],
                                                 side_f[r, s, _STRIBECK],
                                                 side_f[r, s, _SMOOTHING])
                            for j in range(n):
                                total[j] += fr[j]
                        calls.aba(hand[r, s, 1], cfg.ctypes.data, vs.ctypes.data,
                                  total.ctypes.data, acc.ctypes.data)
                        calls.rnea(hand[r, s, 0], cfg.ctypes.data, vs.ctypes.data,
                                   acc.ctypes.data, res.ctypes.data)
                        for j in range(n):
                            lv[12 + s, j] = umeas[r, s, j] - res[j]
                    energy = 0.0
                    for a in range(n):
                        row = 0.0
                        for b in range(n):
                            row += M[a, b] * vs[b]
                        energy += vs[a] * row
                    kinetic += 0.5 * energy
                    if side_i[r, s, _EST] == _OBSERVER:
                        p = side_f[r, s, :_NP]
                        zs = z[r, s]
                        rr, sh = zs[n], zs[n + 1]
                        kx = gain_kx(rr, sh, p)
                        sigma = 0.0
                        for j in range(n):
                            sigma += zs[j] * zs[j]
                        ls[5 + s], ls[7 + s] = rr, sh
                        ls[9 + s], ls[11 + s] = kx, gain_ks(sigma, rr, kx, p)
                        # the observer's Lyapunov term (AugmentedIIObserver.lyapunov)
                        quad = 0.0
                        for a in range(n):
                            row = 0.0
                            for b in range(n):
                                row += M[a, b] * ((vs[b] - zs[b]) / rr)
                            quad += ((vs[a] - zs[a]) / rr) * row
                        st = sigma - sh
                        vo += 0.25 * (2.0 * quad + 2.0 * (rr - p[_CR]) ** 2 + st * st)
                    else:
                        ls[5 + s] = ls[7 + s] = ls[9 + s] = ls[11 + s] = math.nan
                        vo = math.nan
                ls[13] = vo
                dq2 = 0.0
                for j in range(n):
                    dq = q[r, 0, j] - q[r, 1, j]
                    dq2 += dq * (pgain[r, j] * dq)
                ls[14] = kinetic + 0.5 * dq2
                logged[r] = i + 1
            if k == steps:
                status[r, 0], status[r, 1] = _DONE, k
                break
            # 5. plants over the control interval, torques held
            for s in range(2):
                cfg = cfg0 if s == 0 else cfg1
                _advance_plant(rk4, s, side_i[r, s], side_f[r, s], side_v[r, s], hand[r, s, 1],
                               tau[r, s], t, q[r, s], v[r, s], h, substeps, inter[r, s],
                               qsrc[s], qkind[s], cfg, jac, pos[s], force[r, s], work)
            for x in range(4):
                if _blown(q[r, x // 2] if x % 2 == 0 else v[r, x // 2], limits[x % 2]):
                    status[r, 0], status[r, 1] = _BLOWN_UP, k + 1
                    break


# ---- from Teleoperators to arrays and back ----------------------------------------------------
def _estimator_kind(estimator) -> int | None:
    # exact types: a subclass may step differently
    if type(estimator) is TrueVelocity:
        return _STATE
    if type(estimator) is AugmentedIIObserver and estimator.compiled_state() is not None:
        return _OBSERVER
    if type(estimator) is FiniteDifference and estimator.compiled_state() is not None:
        return _FD
    return None


def realism_supported(realism) -> bool:
    """Whether the compiled loop runs ``realism`` (a Realism or None): ideal sensors and
    channels; the plant's errors and friction it runs."""
    return realism is None or (realism.sensor.is_ideal and realism.channel.is_ideal)


def unsupported(tele) -> str | None:
    """Why ``tele`` cannot run in the compiled loop, or None when it can."""
    if not native.load():
        return f"the compiled library is not available ({native.unavailable_reason()})"
    if not realism_supported(tele.realism):
        return "joint sensors and packet channels of realism run in the Python loop"
    for role, side in (("master", tele.master), ("slave", tele.slave)):
        if _estimator_kind(side.estimator) is None:
            return (f"the {role}'s estimator ({side.estimator.name}) runs in the Python loop; "
                    "compiled: the observer without disturbance_hz, state feedback, the "
                    "first-order finite difference")
    return None


def _configuration_map(robot) -> tuple[np.ndarray, np.ndarray]:
    """For each entry of Pinocchio's configuration: which coordinate, and plain/cos/sin."""
    src, kind = np.zeros(robot.nq, np.int64), np.zeros(robot.nq, np.int64)
    src[robot._plain_q], kind[robot._plain_q] = robot._plain_v, 0
    src[robot._cs_q], kind[robot._cs_q] = robot._cs_v, 1
    src[robot._cs_q + 1], kind[robot._cs_q + 1] = robot._cs_v, 2
    return src, kind


def _side_arrays(tele, side, index: int, dt: float):
    """(ints, floats, vectors) of one side, in the layout above."""
    n = tele.nv
    si = np.zeros(_NSI, np.int64)
    sf = np.full(_NSF, math.nan)
    sv = np.zeros((_NSV, n))
    est = side.estimator
    si[_EST] = _estimator_kind(est)
    if si[_EST] == _OBSERVER:
        sf[:_NP] = est.compiled_state()[0]
    elif si[_EST] == _FD:
        cutoff = est.compiled_state()[0]
        # FiniteDifference.step's gain for this dt
        sf[_FD_GAIN] = math.nan if math.isnan(cutoff) else -math.expm1(
            -2.0 * math.pi * cutoff * dt)
    force = tele.human if index == 0 else tele.wall
    si[_HAS_INTERACTION] = force is not None
    si[_FRAME] = side.frame_id
    if index == 0 and force is not None:
        sf[_A], sf[_B], sf[_FREQ] = force.amplitude, force.offset, force.frequency_hz
        sf[_DIR:_DIR + 3] = force._axis
    elif force is not None:
        sf[_A], sf[_B] = force.stiffness, force.damping
        sf[_DIR:_DIR + 3], sf[_POINT:_POINT + 3] = force._normal, force._point
    sv[_K] = side.k
    if side.friction is not None:
        si[_HAS_FRICTION] = 1
        fr = side.friction
        sv[_VISCOUS], sv[_COULOMB], sv[_STICTION] = fr.viscous, fr.coulomb, fr.stiction
        sf[_STRIBECK], sf[_SMOOTHING] = fr.stribeck_velocity, fr.smoothing_velocity
    return si, sf, sv


def _export(side, z: np.ndarray, y: np.ndarray) -> None:
    est, n = side.estimator, side.nv
    kind = _estimator_kind(est)
    if kind == _OBSERVER:
        _, zs, ys = est.compiled_state()
        z[:], y[:] = zs, ys
    elif kind == _FD:
        _, xh, ys = est.compiled_state()
        z[:n], y[:] = xh, ys
    else:
        z[:n] = est.xh


def _restore(side, z: np.ndarray, y: np.ndarray) -> None:
    kind, n = _estimator_kind(side.estimator), side.nv
    if kind == _OBSERVER:
        side.estimator.restore_state(z, y)
    elif kind == _FD:
        side.estimator.restore_state(z[:n], y)
    else:
        side.estimator.restore_state(z[:n])


def run_planned(teles, plan, starts, progress: bool = False, label: str = "") -> list:
    """Run the Teleoperators ``teles`` (one master/slave pair: same joints, same robots'
    joint types) in lockstep with the common ``plan`` from their :meth:`plan`, each from its
    ``start`` (estimators already reset). Returns their results, in order."""
    from .teleop import BLOWUP_POSITION, BLOWUP_VELOCITY, TeleopResult, Progress, _Log, _blown_up

    K, n = len(teles), teles[0].nv
    maps = [_configuration_map(teles[0].master.robot), _configuration_map(teles[0].slave.robot)]
    pair = pair_key(teles[0])
    for tele in teles:
        why = unsupported(tele)
        if why is not None:
            raise IiobsError(f"lockstep: {why}")
        if pair_key(tele) != pair:
            raise IiobsError(
                f"lockstep: runs must share one arm pair ({teles[0].master.robot.name} / "
                f"{teles[0].slave.robot.name}); got {tele.master.robot.name} / "
                f"{tele.slave.robot.name}")
    dt = plan.control_dt
    qsrc = (maps[0][0], maps[1][0])
    qkind = (maps[0][1], maps[1][1])
    flags = np.zeros((K, 3), np.int64)
    pgain = np.zeros((K, n))
    hand = np.zeros((K, 2, 2), np.int64)
    side_i = np.zeros((K, 2, _NSI), np.int64)
    side_f = np.zeros((K, 2, _NSF))
    side_v = np.zeros((K, 2, _NSV, n))
    q, v = np.zeros((K, 2, n)), np.zeros((K, 2, n))
    z, yprev = np.zeros((K, 2, n + 2)), np.zeros((K, 2, n))
    tau, umeas, inter = np.zeros((K, 2, n)), np.zeros((K, 2, n)), np.zeros((K, 2, n))
    force = np.zeros((K, 2, 3))
    cap = 4 + max(int(math.ceil(max(t.delay_master.dbar, t.delay_slave.dbar) / dt))
                  for t in teles)
    ch_t, ch_v = np.zeros((K, 2, cap)), np.zeros((K, 2, cap, n))
    ch_i, ch_last = np.zeros((K, 2, 2), np.int64), np.full((K, 2, 1), -math.inf)
    ch_init = np.zeros((K, 2, n))
    status = np.zeros((K, 4), np.int64)
    size = plan.n_log
    log_t = np.zeros((K, size))
    log_vec = np.zeros((K, size, _NVEC, n))
    log_sc = np.zeros((K, size, _NSC))
    log_3 = np.zeros((K, size, _N3, 3))
    logged = np.zeros(K, np.int64)
    for r, (tele, (qm, qs, vm, vs)) in enumerate(zip(teles, starts)):
        flags[r] = (tele.gravity_compensation, tele.measure_interaction, tele.realism is not None)
        pgain[r] = tele.p
        for s, (side, q0, v0) in enumerate(((tele.master, qm, vm), (tele.slave, qs, vs))):
            hand[r, s] = native.handle(side.robot.model), native.handle(side.model)
            side_i[r, s], side_f[r, s], side_v[r, s] = _side_arrays(tele, side, s, dt)
            q[r, s], v[r, s] = q0, v0
            _export(side, z[r, s], yprev[r, s])
            ch_init[r, s] = side.y
    limits = np.array([BLOWUP_POSITION, BLOWUP_VELOCITY])
    meter = Progress(label, plan.steps) if progress else None
    interrupted = None
    wall_start = time.perf_counter()
    k0 = 0
    try:
        while k0 <= plan.steps:
            k1 = min(k0 + CHUNK, plan.steps + 1)
            ts = np.arange(k0, k1) * dt
            delay = np.empty((K, 2, k1 - k0))
            for r, tele in enumerate(teles):
                delay[r, 0] = tele.delay_master.values(ts)
                delay[r, 1] = tele.delay_slave.values(ts)
            _run(k0, k1, plan.steps, dt, plan.h, plan.substeps, plan.integrator == "rk4",
                 plan.log_every, flags, pgain, hand, side_i, side_f, side_v, qsrc, qkind, q, v,
                 z, yprev, tau, umeas, inter, force, ch_t, ch_v, ch_i, ch_last, ch_init, delay,
                 status, log_t, log_vec, log_sc, log_3, logged, limits)
            k0 = k1
            if meter is not None:
                meter.update(k0 - 1, (k0 - 1) * dt)
            if np.all(status[:, 0] != _RUNNING):
                break
    except KeyboardInterrupt:
        interrupted = f"t = {max(k0 - 1, 0) * dt:.4f} s"  # the last step computed
    wall = time.perf_counter() - wall_start
    if meter is not None:
        meter.done(wall)
    results = []
    names = (list(_Log.VECTORS) + list(_Log.SCALARS)
             + ["force_human", "force_wall", "ee_slave", "ee_master"])
    for r, tele in enumerate(teles):
        i = logged[r]
        arrays = ([log_vec[r, :i, c] for c in range(12)] + [log_sc[r, :i, c] for c in range(_NSC)]
                  + [log_3[r, :i, c] for c in range(_N3)])
        series = dict(zip(names, arrays))
        if tele.realism is not None:
            series["torque_residual_master"] = log_vec[r, :i, 12]
            series["torque_residual_slave"] = log_vec[r, :i, 13]
        code, k, s, detail = status[r]
        diverged = None
        t_stop = k * dt
        if code == _ESTIMATOR_FAILED:
            p = side_f[r, s, :_NP]
            diverged = f"t = {t_stop:.4f} s: " + failure_message(detail, yprev[r, s], z[r, s], p, dt)
        elif code == _BLOWN_UP:
            diverged = _blown_up(t_stop, q[r, 0], v[r, 0], q[r, 1], v[r, 1])
        elif code == _CHANNEL_BACKWARDS:
            raise IiobsError(f"channel: t - d(t) went back in time at t = {t_stop} s")
        for s, side in enumerate((tele.master, tele.slave)):
            _restore(side, z[r, s], yprev[r, s])
            side.tau, side.force, side.interaction = tau[r, s].copy(), force[r, s].copy(), inter[r, s].copy()
            side.u_meas, side.y, side.dt = umeas[r, s].copy(), q[r, s].copy(), dt
        t = log_t[r, :i]
        info = tele.run_info(plan, t, wall / K, engine="compiled")
        if K > 1:
            info["lockstep"] = {"runs": K, "wall_clock_s": wall}
        results.append(TeleopResult(t.copy(), {k: a.copy() for k, a in series.items()}, info,
                                    diverged=diverged,
                                    interrupted=interrupted if code == _RUNNING else None))
    return results


def log_bytes(plan, nv: int) -> int:
    """Bytes of one run's logs in a batch (the log arrays :func:`run_planned` allocates)."""
    return plan.n_log * 8 * (1 + _NVEC * nv + _NSC + _N3 * 3)


def pair_key(tele) -> tuple:
    """Runs with equal keys can share a lockstep batch: same joints, same joint types."""
    return (tele.nv,) + tuple(tuple(a.tolist()) for side in (tele.master, tele.slave)
                              for a in _configuration_map(side.robot))


def simulate_lockstep(teles, duration: float, control_dt: float = 1e-3,
                      plant_dt: float | None = None, initial=None, log_every: int = 1,
                      integrator: str = "rk4", progress: bool = False) -> list:
    """Run the Teleoperators ``teles`` of one arm pair in one compiled loop, with the timing of
    :meth:`Teleoperator.simulate` (same arguments); ``initial``: per run, the keyword arguments
    of its start (``q0_master``, ``v0_slave``, ``init_master``, ...). Each result is the one
    ``simulate`` gives that run alone."""
    if not teles:
        return []
    plan = teles[0].plan(duration, control_dt, plant_dt, log_every, integrator)
    initial = initial if initial is not None else [{}] * len(teles)
    if len(initial) != len(teles):
        raise IiobsError(f"lockstep: {len(teles)} runs but {len(initial)} initial states")
    starts = [tele.start(plan, **init) for tele, init in zip(teles, initial)]
    return run_planned(teles, plan, starts, progress, f"{len(teles)} runs in lockstep")
