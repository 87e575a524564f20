"""Independent dense NumPy implementation of spec Appendix A (VBAKF) and
Appendix B (MCC-EKF) on the small case of tests/local_updates.rs.
Run: python3 dgcc-core/tests/reference/vb_mcc.py  (prints the literals)."""
import numpy as np

np.set_printoptions(precision=17)
truth = np.array([100.0, 200.0, 300.0])
stations = np.array([[0.0, 0, 0], [1000.0, 0, 0], [0, 1000.0, 0]])
x0 = np.array([104.0, 197.0, 302.0, 1.0, -2.0, 0.5])
P0 = np.diag([100.0] * 3 + [25.0] * 3)
s0_ub = 4.0
# ranges: truth + fixed errors; station 1 carries a 12 m outlier
err = np.array([0.3, 12.0, -0.4])
ranges = np.linalg.norm(truth - stations, axis=1) + err
tau, rho, NV = 3.0, 1.0 - np.exp(-4.0), 10

def rows(x):
    p = x[:3]
    rho0 = np.linalg.norm(p - stations, axis=1)
    u = (p - stations) / rho0[:, None]
    H = np.zeros((2, 6)); z = np.zeros(2)
    for r, b in enumerate([1, 2]):
        H[r, :3] = u[0] - u[b]
        z[r] = (ranges[0] - ranges[b]) - (rho0[0] - rho0[b])
    return H, z

R0 = s0_ub * (np.eye(2) + np.ones((2, 2)))

def joseph(P, K, H, R):
    A = np.eye(6) - K @ H
    return A @ P @ A.T + K @ R @ K.T

def vb(x, Pm, state):
    H, z = rows(x)
    n, m = 6, 2
    if state is None:
        u_prev, U_prev = m + 1 + tau, tau * R0
    else:
        u_prev, U_prev = state
    t_hat, T_hat = n + tau + 1, tau * Pm
    u_hat, U_hat = rho * (u_prev - m - 1) + m + 1, rho * U_prev
    dx = np.zeros(6); Pk = Pm.copy()
    for _ in range(NV):
        T = T_hat + Pk + np.outer(dx, dx); t = t_hat + 1
        e = z - H @ dx
        U = U_hat + np.outer(e, e) + H @ Pk @ H.T; u = u_hat + 1
        Pt = T / (t - n - 1); Rt = U / (u - m - 1)
        Pt = (Pt + Pt.T) / 2; Rt = (Rt + Rt.T) / 2
        K = Pt @ H.T @ np.linalg.inv(H @ Pt @ H.T + Rt)
        dx = K @ z
        Pk = joseph(Pt, K, H, Rt); Pk = (Pk + Pk.T) / 2
    return x + dx, Pk, (u, U), Rt

def mcc(x, Pm, sigma=2.0):
    H, z = rows(x)
    Bp = np.linalg.cholesky(Pm); Br = np.linalg.cholesky(R0)
    dx = np.zeros(6); it = 0; conv = False
    for t in range(1, 11):
        it = t
        ex = np.linalg.solve(Bp, -dx); ey = np.linalg.solve(Br, z - H @ dx)
        gx = np.maximum(np.exp(-ex**2 / (2 * sigma**2)), 1e-10)
        gy = np.maximum(np.exp(-ey**2 / (2 * sigma**2)), 1e-10)
        Pt = Bp @ np.diag(1 / gx) @ Bp.T; Rt = Br @ np.diag(1 / gy) @ Br.T
        K = Pt @ H.T @ np.linalg.inv(H @ Pt @ H.T + Rt)
        new = K @ z
        ch = np.linalg.norm(new - dx)
        done = ch == 0 or ch <= 1e-6 * np.linalg.norm(dx)
        dx = new
        if done:
            conv = True; break
    P = joseph(Pm, K, H, R0); P = (P + P.T) / 2
    return x + dx, P, it, conv, Rt

def predict(x, P, dt=0.1, qp=1.0, qv=0.5):
    F = np.eye(6); F[:3, 3:] = dt * np.eye(3)
    Q = np.diag([qp**2] * 3 + [qv**2] * 3)
    return F @ x, F @ P @ F.T + Q

x1, P1, st, Rt1 = vb(x0, P0, None)
xp, Pp = predict(x1, P1)
x2, P2, st2, Rt2 = vb(xp, Pp, st)
print("VB epoch0 x", repr(x1)); print("VB epoch0 P diag", repr(np.diag(P1))); print("VB epoch0 P01", P1[0, 1])
print("VB epoch0 Rt diag", repr(np.diag(Rt1)), "u", st[0])
print("VB epoch1 x", repr(x2)); print("VB epoch1 P diag", repr(np.diag(P2)))
xm, Pmcc, it, conv, Rtm = mcc(x0, P0)
print("MCC x", repr(xm)); print("MCC P diag", repr(np.diag(Pmcc))); print("MCC P01", Pmcc[0, 1]); print("MCC it", it, conv)
print("MCC Rt diag", repr(np.diag(Rtm)))
