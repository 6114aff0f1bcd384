"""cbfpy (JAX) on the UAV baseline CLF-CBF step, with its two QP back-ends.

cbfpy builds the QP itself from the configuration below: the UAV dynamics f, g (no wind),
the four box barriers through `h_2` (relative degree 2) with `alpha(h) = alpha_2(h) = 4 h`,
which gives its row b'' + 8 b' + 16 b >= 0 (k0 = 16, k1 = 8), the cost
1/2 |u|^2 + m/2 delta^2 (H = I, clf_relaxation_penalty = m = 0.01), all by JAX autodiff
inside one jitted `controller(z, z_des)` call.

drcbf's path-following CLF (25)-(28) has no cbfpy form short of reimplementing it in JAX.
Its row at each state is passed in instead: `V_1(z, z_des) = p0 psi + p1 theta' + p2` with
gamma(V) = V and (p0, p1, p2) in `z_des`, chosen so that cbfpy's CLF row
LgV u - delta <= -LfV - gamma(V) is drcbf's `gain . u - delta <= bound` at that state (LfV
is 0: f has no psi or theta' component). The step timed is one `controller` call
(row assembly by autodiff and the QP solve) with the block until the result is ready.

- `cbfpy + qpax`: relax_qp = False, the hard-constrained QP solved by qpax's interior
  point method to solver_tol = 1e-8;
- `cbfpy + elastiqp`: ElastiQP has only the elastic form, so every row, the CLF row
  included, gets an L1 slack (penalties: 1e8 on the barriers, clf_relaxation_penalty =
  0.01 on the CLF row, which is cbfpy's rule): where drcbf's CLF slack delta exceeds 1,
  the marginal cost m delta of delta passes the L1 penalty m, the elastic slack takes
  over and the input differs; such states count as disagreements.
"""

import numpy as np


def _make(backend):
    def make(data, asm):
        import jax
        import jax.numpy as jnp
        from cbfpy import CLFCBF, CLFCBFConfig

        jax.config.update("jax_enable_x64", True)
        va, xb, yb = asm.va, asm.xb, asm.yb
        m = data["parameters"]["slack_weight"]

        class UavConfig(CLFCBFConfig):
            def __init__(self):
                if backend == "qpax":
                    super().__init__(n=5, m=2, relax_qp=False, clf_relaxation_penalty=m,
                                     solver_tol=1e-8, backend="qpax")
                else:
                    super().__init__(n=5, m=2, relax_qp=True, clf_relaxation_penalty=m,
                                     cbf_relaxation_penalty=1e8, solver_tol=1e-8,
                                     backend="elastiqp")

            def f(self, z):
                return jnp.array([va * jnp.cos(z[2]), va * jnp.sin(z[2]), 0.0, z[4], 0.0])

            def g(self, z):
                return jnp.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])

            def h_2(self, z):
                return jnp.array([xb + z[0], xb - z[0], yb + z[1], yb - z[1]])

            def alpha(self, h):
                return 4.0 * h

            def alpha_2(self, h):
                return 4.0 * h

            def V_1(self, z, z_des):
                return jnp.array([z_des[0] * z[2] + z_des[1] * z[4] + z_des[2]])

        ctl = CLFCBF.from_config(UavConfig())
        z_des = np.zeros(5)

        def step(x, gain, bound):
            # the affine stand-in V whose row is drcbf's CLF row at x
            z_des[0], z_des[1] = gain[0], gain[1]
            z_des[2] = -bound - gain[0] * x[2] - gain[1] * x[4]
            u = ctl.controller(jnp.asarray(x), jnp.asarray(z_des)).block_until_ready()
            return np.asarray(u)

        return step

    return make


WHAT = "rows by JAX autodiff + QP, one jitted controller call"
PEERS = [
    ("cbfpy + qpax", _make("qpax"), WHAT),
    ("cbfpy + elastiqp", _make("elastiqp"), WHAT),
]
