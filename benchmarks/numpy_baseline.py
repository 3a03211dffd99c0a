"""A plain NumPy float64 loop of one alignment run: the baseline of the throughput benchmark.

Same algorithm as aligncore (smoothstep turntable profile, Gauss-Legendre increments,
sensor errors, quaternion strapdown with coning/sculling, 13-state filter with Phi
accumulated per sample and a Joseph update at 10 Hz), written the way a loop-based tool
would: one Python step per IMU sample, NumPy for the small vectors and matrices.
"""

import math

import numpy as np

W_IE = 7.292115e-5
GL_X = np.array([-math.sqrt(0.6), 0.0, math.sqrt(0.6)])
GL_W = np.array([5 / 9, 8 / 9, 5 / 9])


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rodrigues(axis, ang):
    k = skew(axis)
    return np.eye(3) + math.sin(ang) * k + (1 - math.cos(ang)) * (k @ k)


def qmul(p, q):
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def rv2q(rv):
    t = math.sqrt(rv @ rv)
    if t < 1e-12:
        return np.array([1.0, *(0.5 * rv)])
    return np.array([math.cos(t / 2), *(math.sin(t / 2) / t * rv)])


def q2m(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


class Profile:
    def __init__(self, segments):
        """segments: list of (axis index or None, angle rad, duration s, ramp s)."""
        self.seg = segments
        self.start = np.cumsum([0.0] + [s[2] for s in segments])[:-1]

    def angles_rates(self, t):
        th, rt = [], []
        for (ax, a, d, tau), t0 in zip(self.seg, self.start):
            if ax is None:
                th.append(0.0)
                rt.append(0.0)
                continue
            wc = a / (d - tau)
            u = t - t0
            up = min(max(u / tau, 0.0), 1.0)
            dn = min(max((d - u) / tau, 0.0), 1.0)
            cr = min(max(u - tau, 0.0), d - 2 * tau)
            si = lambda x: x**3 - 0.5 * x**4  # noqa: E731
            s = lambda x: x * x * (3 - 2 * x)  # noqa: E731
            th.append(wc * (tau * si(up) + cr + tau * (0.5 - si(dn))))
            rt.append(wc * s(up) * s(dn))
        return th, rt

    def c_b_p_rate(self, t):
        th, rt = self.angles_rates(t)
        c = np.eye(3)
        w = np.zeros(3)
        for (ax, _, _, _), a, r in zip(self.seg, th, rt):
            if ax is not None:
                e = np.eye(3)[ax]
                c = c @ rodrigues(e, a)
                w += e * r
        return c, w


def run(profile, n_samples, fs, lat, height, g, errs, sig, p0, r_vel, phi0, rng, measured=None):
    """One alignment. errs: dict of the run's constant errors; sig: noise sigmas; returns final C_n_p."""
    dt = 1.0 / fs
    w_ie = W_IE * np.array([0.0, math.cos(lat), math.sin(lat)])
    f_n = np.array([0.0, 0.0, g])
    e2 = 0.0066943799901413165
    w_ = 1 - e2 * math.sin(lat) ** 2
    rn = 6378137.0 / math.sqrt(w_) + height
    rm = 6378137.0 * (1 - e2) / w_**1.5 + height
    mg = np.eye(3) + np.diag(errs["gsf"]) + errs["gmis"]
    ma = np.eye(3) + np.diag(errs["asf"]) + errs["amis"]
    c0 = rodrigues(np.array([0.0, 0.0, 1.0]), 0.0)
    q = rv2q(-phi0)
    q = qmul(q, _m2q(c0))
    v = np.zeros(3)
    dth_prev = np.zeros(3)
    dv_prev = np.zeros(3)
    scale = np.array([2.9e-4] * 3 + [1e-3] * 3 + [4.85e-9] * 3 + [9.8e-5] * 3 + [1e-5])
    n = 13
    P = np.diag((p0 / scale) ** 2)
    x = np.zeros(n)
    fb = np.zeros(n)
    H = np.zeros((3, n))
    H[:, 3:6] = np.eye(3)
    R = np.diag((r_vel / 1e-3) ** 2 * np.ones(3))
    k = 10
    Phi = np.eye(n)
    Q = np.zeros((n, n))
    markov = errs["markov0"]
    for j in range(1, n_samples + 1):
        t = j * dt
        if measured is None:
            dth0 = np.zeros(3)
            dv0 = np.zeros(3)
            for xg, wg in zip(GL_X, GL_W):
                c_b_p, w_bp = profile.c_b_p_rate(t - 0.5 * dt + 0.5 * dt * xg)
                c_p_n = c_b_p.T
                dth0 += 0.5 * dt * wg * (c_p_n @ w_ie + w_bp)
                dv0 += 0.5 * dt * wg * (c_p_n @ f_n)
            z = rng.standard_normal(9)
            dth = mg @ dth0 + (errs["gb"] + markov) * dt + sig["arw"] * math.sqrt(dt) * z[0:3]
            dv = ma @ dv0 + errs["ab"] * dt + sig["vrw"] * math.sqrt(dt) * z[3:6]
            markov = sig["mphi"] * markov + sig["mdrive"] * z[6:9]
        else:
            dth, dv = measured[0][j - 1], measured[1][j - 1]
        mgc = np.zeros((3, 3))
        mgc[2, 2] = fb[12]
        dth = dth - fb[6:9] * dt - mgc @ dth
        dv = dv - fb[9:12] * dt
        c = q2m(q)
        w = dth / dt
        F = np.zeros((n, n))
        F[0:3, 0:3] = -skew(w_ie)
        F[0, 4] = -1 / rm
        F[1, 3] = 1 / rn
        F[2, 3] = math.tan(lat) / rn
        F[0:3, 6:9] = -c
        F[3:6, 0:3] = skew(f_n)  # still base: f^n from gravity, as aligncore's default specific_force
        F[3:6, 3:6] = -skew(2 * w_ie)
        F[3:6, 9:12] = c
        F[0:3, 12] = -c[:, 2] * w[2]
        Fs = F * scale[None, :] / scale[:, None]
        A = Fs * dt
        ph = np.eye(n) + A + 0.5 * A @ A
        Qc = np.zeros((n, n))
        Qc[0:3, 0:3] = sig["arw"] ** 2 * np.eye(3)
        Qc[3:6, 3:6] = sig["vrw"] ** 2 * np.eye(3)
        Qs = Qc / (scale[:, None] * scale[None, :])
        Phi = ph @ Phi
        Q = ph @ Q @ ph.T + Qs * dt
        con = np.cross(dth_prev, dth) / 12
        scul = (np.cross(dth_prev, dv) + np.cross(dv_prev, dth)) / 12
        dvb = dv + 0.5 * np.cross(dth, dv) + scul
        dvn = c @ dvb - 0.5 * np.cross(w_ie * dt, c @ dvb)
        v = v + dvn + (np.array([0, 0, -g]) - np.cross(2 * w_ie, v)) * dt
        q = qmul(rv2q(-w_ie * dt), qmul(q, rv2q(dth + con)))
        q /= np.linalg.norm(q)
        dth_prev, dv_prev = dth, dv
        if j % k == 0:
            x = Phi @ x
            P = Phi @ P @ Phi.T + Q
            P = 0.5 * (P + P.T)
            S = H @ P @ H.T + R
            K = np.linalg.solve(S, H @ P).T
            x = x + K @ (v / 1e-3 - H @ x)
            a = np.eye(n) - K @ H
            P = a @ P @ a.T + K @ R @ K.T
            P = 0.5 * (P + P.T)
            xs = x * scale
            q = qmul(rv2q(xs[0:3]), q)
            q /= np.linalg.norm(q)
            v = v - xs[3:6]
            fb[6:] += xs[6:]
            x = np.zeros(n)
            Phi = np.eye(n)
            Q = np.zeros((n, n))
    return q2m(q)


def _m2q(c):
    w = math.sqrt(max(0.0, 1 + c[0, 0] + c[1, 1] + c[2, 2])) / 2
    return np.array([w, (c[2, 1] - c[1, 2]) / (4 * w), (c[0, 2] - c[2, 0]) / (4 * w), (c[1, 0] - c[0, 1]) / (4 * w)])
