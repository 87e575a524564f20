"""Closed-loop NumPy re-implementation (docs/mcc-weak-geometry.md) of one cooperative filter over a
three-UAV dataset: spec §2 prediction, §3 rows, §4 R, the local update
(D-EKF §5 or MCC-EKF Appendix B, with switches for other readings), §6 Fast
CI with the perfect link. Independent of the Rust code.

usage: closed_loop.py DATASET VARIANT [key=value ...]
VARIANT: ekf (D-EKF) | mcc (Appendix B; keys change the reading:
  sigma=2 bandwidth, floor=1e-10 weight floor, iters=10 (1: kernel on the
  innovation only), whiten=R (Appendix B) | S (residual whitened by the
  Cholesky factor of H P- H^T + R) | none (kernel on metres), log=K prints
  the errors every K epochs)
"""
import sys, csv, numpy as np
from collections import defaultdict
sys.path.insert(0, __file__.rsplit('/', 1)[0])
from mcc_ref import read_site, rows, N, L

def load(d):
    ub, uu = defaultdict(list), defaultdict(list)
    eps = set()
    for r in csv.DictReader(open(f"{d}/ub.csv")):
        k = (int(r['epoch']), int(r['uav'])); ub[k].append((int(r['station']), float(r['range_m']))); eps.add(int(r['epoch']))
    for r in csv.DictReader(open(f"{d}/uu.csv")):
        k = (int(r['epoch']), int(r['uav'])); uu[k].append((int(r['peer']), float(r['range_m']))); eps.add(int(r['epoch']))
    x = np.zeros(N)
    for r in csv.DictReader(open(f"{d}/init.csv")):
        u = int(r['uav'])
        x[3*u:3*u+3] = [float(r[k]) for k in ('e_m', 'n_m', 'u_m')]
        x[9+3*u:9+3*u+3] = [float(r[k]) for k in ('ve_mps', 'vn_mps', 'vu_mps')]
    truth = {}
    for r in csv.DictReader(open(f"{d}/truth.csv")):
        truth[(int(r['epoch']), int(r['uav']))] = np.array([float(r[k]) for k in ('e_m', 'n_m', 'u_m')])
    return sorted(eps), ub, uu, x, truth

def mcc(P, H, z, R, sigma, floor, iters, whiten, tol=1e-6):
    Bp = np.linalg.cholesky(P); Br = np.linalg.cholesky(R)
    Wy = {'R': Br, 'S': np.linalg.cholesky(H @ P @ H.T + R), 'none': np.eye(len(z))}[whiten]
    Wx = Bp if whiten != 'none' else np.eye(N)
    dx = np.zeros(N); K = None; g_last = None
    for t in range(iters):
        ex = np.linalg.solve(Wx, -dx); ey = np.linalg.solve(Wy, z - H @ dx)
        gx = np.maximum(np.exp(-ex**2 / (2 * sigma**2)), floor)
        gy = np.maximum(np.exp(-ey**2 / (2 * sigma**2)), floor)
        Pt = Bp @ np.diag(1 / gx) @ Bp.T; Rt = Br @ np.diag(1 / gy) @ Br.T
        K = Pt @ H.T @ np.linalg.inv(H @ Pt @ H.T + Rt)
        new = K @ z; ch = np.linalg.norm(new - dx); done = ch == 0 or ch <= tol * np.linalg.norm(dx)
        dx = new; g_last = gy
        if done: break
    A = np.eye(N) - K @ H
    return dx, A @ P @ A.T + K @ R @ K.T, g_last

def ekf(P, H, z, R):
    S = H @ P @ H.T + R; K = P @ H.T @ np.linalg.inv(S); A = np.eye(N) - K @ H
    return K @ z, A @ P @ A.T + K @ R @ K.T, None

def spd(P):
    try: np.linalg.cholesky(P); return True
    except np.linalg.LinAlgError: return False

def run(d, variant, opts, log_every=0):
    site, master = read_site(d)
    epochs, ub, uu, x, truth = load(d)
    P = np.diag([100.0] * 9 + [25.0] * 9)
    dt = 0.1; F = np.eye(N); F[:9, 9:] = dt * np.eye(9); Q = np.diag([1.0] * 9 + [0.25] * 9)
    err = np.zeros((len(epochs), L)); wsum = np.zeros((len(epochs), L))
    for ei, e in enumerate(epochs):
        if ei > 0:
            x = F @ x; P = F @ P @ F.T + Q
        posts = []
        for i in range(L):
            H, z, R, m_uu, ref = rows(i, x, uu[(e, i)], ub[(e, i)], site, master)
            xi, Pi = x, P
            if len(z):
                try:
                    if variant == 'ekf': dx, Pp, g = ekf(P, H, z, R)
                    else: dx, Pp, g = mcc(P, H, z, R, **opts)
                    Pp = (Pp + Pp.T) / 2
                    if spd(Pp) and np.all(np.isfinite(dx)): xi, Pi = x + dx, Pp
                    if g is not None: wsum[ei, i] = g[m_uu:].sum() / max(1, len(z) - m_uu)
                except np.linalg.LinAlgError:
                    pass
            posts.append((xi, Pi))
        # Fast CI over all three (perfect link), deviations from UAV 0's state.
        tr = np.array([1 / np.trace(Pj) for _, Pj in posts]); w = tr / tr.sum()
        Y = sum(wj * np.linalg.inv(Pj) for wj, (_, Pj) in zip(w, posts))
        b = sum(wj * np.linalg.solve(Pj, xj - posts[0][0]) for wj, (xj, Pj) in zip(w, posts))
        P = np.linalg.inv(Y); P = (P + P.T) / 2; x = posts[0][0] + P @ b
        for i in range(L):
            err[ei, i] = np.linalg.norm(x[3*i:3*i+3] - truth[(e, i)])
        if log_every and e % log_every == 0:
            print(e, ' '.join(f"{v:.1f}" for v in err[ei]), ' '.join(f"{v:.2g}" for v in wsum[ei]), flush=True)
    return np.array(epochs), err, wsum

if __name__ == '__main__':
    d, variant = sys.argv[1], sys.argv[2]
    opts = dict(sigma=2.0, floor=1e-10, iters=10, whiten='R')
    log_every = 0
    for kv in sys.argv[3:]:
        k, v = kv.split('=')
        if k == 'log': log_every = int(v)
        else: opts[k] = v if k == 'whiten' else (int(v) if k == 'iters' else float(v))
    ep, err, wsum = run(d, variant, opts, log_every)
    post = ep >= 300
    rms = np.sqrt((err[post] ** 2).mean(axis=1))
    print(f"{d} {variant} {' '.join(sys.argv[3:])}: post-convergence RMS3D(t) mean {rms.mean():.2f} m, "
          f"P95 {np.percentile(rms, 95):.2f} m, max {rms.max():.1f} m")
