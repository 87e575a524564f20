"""Independent dense NumPy implementation of spec §3 (rows), §4 (R) and
Appendix B (the MCC-EKF local update), for the study in
docs/mcc-weak-geometry.md. Written from the spec, not from the Rust code.

Input: a dataset directory (docs/formats.md) and a trace written by
`cargo run --release -p dgcc-host --example mcc_trace -- DATASET FROM TO TRACE`
(the prior x-, P- each local update saw, the raw ranges, Rust's posterior).

  python3 mcc_ref.py compare DATASET TRACE          Rust vs NumPy per 100 epochs
  python3 mcc_ref.py mechanism DATASET TRACE UAV STEP   weights, residuals, errors
  python3 mcc_ref.py sensitivity DATASET TRACE FROM     rounding sensitivity check
"""
import csv
import sys

import numpy as np

L, N = 3, 18
S_UU, S_UB = 1.5**2, 2.0**2


def read_site(d):
    st, ref = {}, None
    for r in csv.DictReader(open(f"{d}/site.csv")):
        st[int(r['station'])] = np.array([float(r['e_m']), float(r['n_m']), float(r['u_m'])])
        if r['reference'] == '1':
            ref = int(r['station'])
    ids = sorted(st)
    return np.array([st[i] for i in ids]), ids.index(ref)


def read_truth(d):
    t = {}
    for r in csv.DictReader(open(f"{d}/truth.csv")):
        t[(int(r['epoch']), int(r['uav']))] = np.array([float(r[k]) for k in ('e_m', 'n_m', 'u_m')])
    return t


def records(path):
    rec = None
    for line in open(path):
        tok = line.split()
        if tok[0] == 'rec':
            if rec:
                yield rec
            rec = dict(epoch=int(tok[1]), uav=int(tok[2]), outcome=tok[3], iters=int(tok[4]),
                       conv=tok[5] == 'true', ref=None if tok[6] == '-' else int(tok[6]))
        elif tok[0] in ('uu', 'ub'):
            v = tok[1:]
            rec[tok[0]] = [(int(v[i]), float(v[i + 1])) for i in range(0, len(v), 2)]
        else:
            a = np.array([float(x) for x in tok[1:]])
            if a.size == N * N:
                a = a.reshape(N, N, order='F')
            rec[tok[0]] = a
    if rec:
        yield rec


def rows(i, x, uu, ub, site, master):
    """§3: U-U rows by ascending peer, then single differences by ascending
    station; reference: the master if visible, else the highest elevation."""
    def p(u):
        return x[3 * u:3 * u + 3]
    H, z = [], []
    for j, rng in sorted(uu):
        d = p(i) - p(j)
        r0 = np.linalg.norm(d)
        h = np.zeros(N)
        h[3 * i:3 * i + 3] = d / r0
        h[3 * j:3 * j + 3] = -d / r0
        H.append(h)
        z.append(rng - r0)
    m_uu = len(z)
    vis = dict(ub)
    ref = None
    if len(vis) >= 2:
        if master in vis:
            ref = master
        else:
            def elev(b):
                d = p(i) - site[b]
                return np.arctan2(d[2], np.hypot(d[0], d[1]))
            ref = max(sorted(vis), key=lambda b: (elev(b), -b))
        r0 = {b: np.linalg.norm(p(i) - site[b]) for b in vis}
        uref = (p(i) - site[ref]) / r0[ref]
        for b in sorted(vis):
            if b == ref:
                continue
            h = np.zeros(N)
            h[3 * i:3 * i + 3] = uref - (p(i) - site[b]) / r0[b]
            H.append(h)
            z.append((vis[ref] - vis[b]) - (r0[ref] - r0[b]))
    m_sd = len(z) - m_uu
    R = np.zeros((m_uu + m_sd,) * 2)
    R[:m_uu, :m_uu] = S_UU * np.eye(m_uu)
    R[m_uu:, m_uu:] = S_UB * (np.eye(m_sd) + np.ones((m_sd, m_sd)))
    return np.array(H).reshape(-1, N), np.array(z), R, m_uu, ref


def mcc_update(P, H, z, R, sigma=2.0, floor=1e-10, tmax=10, tol=1e-6, trace=None):
    """Appendix B, literally."""
    Bp = np.linalg.cholesky(P)
    Br = np.linalg.cholesky(R)
    dx = np.zeros(N)
    conv = False
    K = None
    for t in range(1, tmax + 1):
        ex = np.linalg.solve(Bp, -dx)
        ey = np.linalg.solve(Br, z - H @ dx)
        gx = np.maximum(np.exp(-ex**2 / (2 * sigma**2)), floor)
        gy = np.maximum(np.exp(-ey**2 / (2 * sigma**2)), floor)
        Pt = Bp @ np.diag(1 / gx) @ Bp.T
        Rt = Br @ np.diag(1 / gy) @ Br.T
        K = Pt @ H.T @ np.linalg.inv(H @ Pt @ H.T + Rt)
        new = K @ z
        if trace is not None:
            trace.append(dict(t=t, ex=ex, ey=ey, gx=gx, gy=gy, dx=new))
        ch = np.linalg.norm(new - dx)
        done = ch == 0 or ch <= tol * np.linalg.norm(dx)
        dx = new
        if done:
            conv = True
            break
    A = np.eye(N) - K @ H
    Pp = A @ P @ A.T + K @ R @ K.T
    return dx, (Pp + Pp.T) / 2, t, conv


def compare(d, trf):
    site, master = read_site(d)
    bins = {}
    for rec in records(trf):
        H, z, R, m_uu, ref = rows(rec['uav'], rec['xprior'], rec['uu'], rec['ub'], site, master)
        dx, Pp, it, conv = mcc_update(rec['pprior'], H, z, R)
        e = np.max(np.abs(dx - (rec['xpost'] - rec['xprior'])))
        ep = np.max(np.abs(Pp - rec['ppost'])) / np.max(np.abs(Pp))
        o = bins.setdefault(rec['epoch'] // 100 * 100, [0.0, 0.0, 0, 0, 0])
        o[0] = max(o[0], e)
        o[1] = max(o[1], ep)
        o[2] += (it, conv) != (rec['iters'], rec['conv'])
        o[3] += ref != rec['ref']
        o[4] += 1
    for b in sorted(bins):
        o = bins[b]
        print(f"epochs {b}-{b + 99}: {o[4]} updates, max |dx_numpy - dx_rust| {o[0]:.1e} m, "
              f"max rel |P+ diff| {o[1]:.1e}, iteration-count mismatches {o[2]}, reference mismatches {o[3]}")


def mechanism(d, trf, uav, step):
    site, master = read_site(d)
    truth = read_truth(d)
    print("| epoch | prior error (m) | prior std (m) | SDs | max abs z_SD (m) | abs e_y of the SDs, iteration 1 "
          "| g_y of the SDs, last iteration | NIS per row | iterations |")
    print("|---|---|---|---|---|---|---|---|---|")
    for rec in records(trf):
        if rec['uav'] != uav or rec['epoch'] % step:
            continue
        x, P = rec['xprior'], rec['pprior']
        H, z, R, m_uu, ref = rows(uav, x, rec['uu'], rec['ub'], site, master)
        tr = []
        mcc_update(P, H, z, R, trace=tr)
        err = np.linalg.norm(x[3 * uav:3 * uav + 3] - truth[(rec['epoch'], uav)])
        std = np.sqrt(np.trace(P[3 * uav:3 * uav + 3, 3 * uav:3 * uav + 3]))
        nis = z @ np.linalg.solve(H @ P @ H.T + R, z) / len(z)
        sd = slice(m_uu, None)
        ey = ' '.join(f"{v:.1f}" for v in np.abs(tr[0]['ey'][sd]))
        gy = ' '.join(f"{v:.2g}" for v in tr[-1]['gy'][sd])
        zmax = np.max(np.abs(z[sd])) if len(z) > m_uu else 0.0
        print(f"| {rec['epoch']} | {err:.1f} | {std:.1f} | {len(z) - m_uu} | {zmax:.1f} | {ey} | {gy} "
              f"| {nis:.1f} | {len(tr)} |")


def sensitivity(d, trf, lo):
    """How far does the NumPy update move under 1e-15 relative perturbations
    of its inputs? Compared with its distance from Rust's."""
    site, master = read_site(d)
    rng = np.random.default_rng(0)
    out = []
    for rec in records(trf):
        if rec['epoch'] < lo:
            continue
        H, z, R, m_uu, ref = rows(rec['uav'], rec['xprior'], rec['uu'], rec['ub'], site, master)
        dx, _, it, _ = mcc_update(rec['pprior'], H, z, R)
        diff = np.max(np.abs(dx - (rec['xpost'] - rec['xprior'])))
        spread = 0.0
        for _ in range(5):
            E = rng.standard_normal((N, N)) * 1e-15
            F = rng.standard_normal(R.shape) * 1e-15
            dx2, _, _, _ = mcc_update(rec['pprior'] * (1 + (E + E.T) / 2), H, z, R * (1 + (F + F.T) / 2))
            spread = max(spread, np.max(np.abs(dx2 - dx)))
        out.append((diff, spread, rec['epoch'], rec['uav']))
    out.sort(reverse=True)
    for o in out[:5]:
        print(f"epoch {o[2]} UAV{o[3] + 1}: |numpy - rust| {o[0]:.1e} m; numpy against itself under "
              f"1e-15 relative input perturbations {o[1]:.1e} m")


if __name__ == '__main__':
    cmd = sys.argv[1]
    if cmd == 'compare':
        compare(sys.argv[2], sys.argv[3])
    elif cmd == 'mechanism':
        mechanism(sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5]))
    elif cmd == 'sensitivity':
        sensitivity(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    else:
        sys.exit(__doc__)
