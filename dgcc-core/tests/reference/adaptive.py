"""Spec §5.1 written out independently, over the scripted sums of
tests/adaptive.rs, for the four layouts. Prints (var, lambda) per epoch.
Run: python3 dgcc-core/tests/reference/adaptive.py"""
alpha, gamma, lmin, lmax, eta = 0.3, 0.3, 0.5, 1.0, 0.5
s0_uu, s0_ub = 1.5**2, 2.0**2
# (m_uu, m_ub, vtv_uu, vtv_ub, tr_uu, tr_ub)
script = [
    (2, 5, 4.5, 30.0, 60.0, 40.0),
    (2, 5, 3.0, 25.0, 8.0, 6.0),
    (0, 4, 0.0, 18.0, 0.0, 4.0),
    (2, 5, 200.0, 22.0, 3.0, 2.5),
    (2, 0, 2.0, 0.0, 2.0, 0.0),
    (1, 5, 1.0, 60.0, 1.5, 2.0),
]

class G:
    def __init__(self): self.started = False
    def step(self, m, vtv, tr, prior, c, floor, comp):
        q, h = vtv / m, tr / m
        if not self.started:
            s_prev, r_prev, l_prev = prior + h, prior, 1.0
        else:
            s_prev, r_prev, l_prev = self.s, self.r, self.l
        s = (1 - alpha) * s_prev + alpha * q
        if comp:
            l0 = (s - r_prev) / h if h > 1e-12 else l_prev
            l = min(max(gamma * l0 + (1 - gamma) * l_prev, lmin), lmax)
        else:
            l = 1.0
        r = s - l * h
        self.s, self.r, self.l, self.started = s, r, l, True
        return max(floor, r / c), l

for comp in (False, True):
    g = G()
    print("unified compensate=%s" % comp)
    for (muu, mub, vu, vb, tu, tb) in script:
        m = muu + mub
        prior = (muu * s0_uu + 2 * mub * s0_ub) / m
        fb = min(s0_uu, 2 * s0_ub) if muu and mub else (s0_uu if muu else 2 * s0_ub)
        print("  (%r, %r)," % g.step(m, vu + vb, tu + tb, prior, 1.0, eta * fb, comp))
for comp in (False, True):
    gu, gb = G(), G()
    print("grouped compensate=%s" % comp)
    for (muu, mub, vu, vb, tu, tb) in script:
        a = gu.step(muu, vu, tu, s0_uu, 1.0, eta * s0_uu, comp) if muu else None
        b = gb.step(mub, vb, tb, 2 * s0_ub, 2.0, eta * s0_ub, comp) if mub else None
        print("  (%r, %r)," % (a, b))
