"""The UAV baseline CLF-CBF QP, assembled from a state the way every peer does it.

z = (u_psi, u_theta, delta),  min 1/2 z^T H z  s.t.  A z <= b,  H = diag(1, 1, m):

- four box barriers of relative degree 2, b = xb + px, xb - px, yb + py, yb - py, with
  the cascade b'' + k1 b' + k0 b >= 0 (k0 = 16, k1 = 8) and no disturbance
  information: phi_0 + phi_1 u >= 0, written -phi_1 u <= phi_0;
- the path-following CLF row gain . u - delta <= bound, taken as given (drcbf computes it
  and writes it into the states file).
"""

import math


class Assembler:
    """Fills the rows of one state into caller-owned buffers (lists or numpy arrays)."""

    def __init__(self, parameters):
        self.va = parameters["va"]
        self.xb = parameters["xb"]
        self.yb = parameters["yb"]
        self.k0 = parameters["k0"]
        self.k1 = parameters["k1"]

    def rows(self, x, gain, bound, a, b):
        """Writes A (5 x 3, row-major indexable a[i][j]) and b (5) for state x."""
        va, k0, k1 = self.va, self.k0, self.k1
        s, c = math.sin(x[2]), math.cos(x[2])
        vx, vy = va * c, va * s
        gx, gy = -va * s, va * c
        # phi_0 and phi_1[0] of x_low, x_high, y_low, y_high; phi_1[1] = 0
        phi = (
            (k0 * (self.xb + x[0]) + k1 * vx, gx),
            (k0 * (self.xb - x[0]) - k1 * vx, -gx),
            (k0 * (self.yb + x[1]) + k1 * vy, gy),
            (k0 * (self.yb - x[1]) - k1 * vy, -gy),
        )
        for i, (p0, p1) in enumerate(phi):
            a[i][0] = -p1
            a[i][1] = 0.0
            a[i][2] = 0.0
            b[i] = p0
        a[4][0] = gain[0]
        a[4][1] = gain[1]
        a[4][2] = -1.0
        b[4] = bound
