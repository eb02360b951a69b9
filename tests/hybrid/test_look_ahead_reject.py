"""cost21: kernels.impact_ahead passes over a partner farther off along an axis than the step lets
the two close, before its square roots. It must answer as the test it stands for, written out here
over every pair with numpy: a body particle and a partner (another body's particle, an active
static) whose gap d - 2r is within (|v_i - v_j| + kick) horizon and whose closing speed along the
line of centres plus kick is above the trigger. Random states with partners placed at that gap's
edge (just inside and just outside) in random directions, partners moving fast as well as still,
so that a reject drawn tighter than the relative speed allows (the partner's own speed, or the
kick, left out) would miss pairs the test counts."""

import numpy as np

from chahan.hybrid import kernels as K


def brute(x, v, body, sx, sv, active, r, horizon, trigger, kick):
    reach = 2.0 * r
    for X, V, bodies in ((sx[active], sv[active], False), (x, v, True)):
        d = X[None, :, :] - x[:, None, :]
        u = v[:, None, :] - V[None, :, :]
        dn, un = np.linalg.norm(d, axis=2), np.linalg.norm(u, axis=2)
        near = (dn - reach <= (un + kick) * horizon) & (dn > 0.0)
        if bodies:
            near &= body[:, None] != body[None, :]
        closing = np.einsum("ijk,ijk->ij", u, d) / np.where(dn > 0.0, dn, 1.0)
        if (near & (closing + kick > trigger)).any():
            return True
    return False


def test_the_look_ahead_answers_as_its_test_over_every_pair(ahead=K.impact_ahead):
    rng = np.random.default_rng(21)
    r, horizon, trigger = 0.006, 1.0 / 60.0, 1.0
    answers = []
    for trial in range(400):
        kick = rng.choice([0.0, 0.16, 0.8])
        x = rng.uniform(-0.05, 0.05, (3, 3))
        v = rng.normal(0.0, 0.8, (3, 3))
        body = np.array([0, 0, 1])
        sx = rng.uniform(-0.05, 0.05, (4, 3))
        sv = rng.normal(0.0, 0.3 if trial % 2 else 1.5, (4, 3))
        active = np.array([True, True, True, trial % 3 != 0])
        # one partner placed at the gap's edge from particle 0, along a random direction
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        edge = 1.0 + rng.choice([-1e-6, 1e-6])
        if trial % 2:  # a static closing on it at 0.5-3 m/s
            sv[0] = v[0] - n * rng.uniform(0.5, 3.0)
            u = np.linalg.norm(v[0] - sv[0])
            sx[0] = x[0] + n * (2 * r + (u + kick) * horizon * edge)
        else:
            u = np.linalg.norm(v[0] - v[2])
            x[2] = x[0] + n * (2 * r + (u + kick) * horizon * edge)
        want = brute(x, v, body, sx, sv, active, r, horizon, trigger, kick)
        got = ahead(x, v, body, 3, sx, sv, active, 4, r, horizon, trigger, kick)
        assert got == want, trial
        answers.append(want)
    assert 50 < sum(answers) < 350  # both answers are met often
