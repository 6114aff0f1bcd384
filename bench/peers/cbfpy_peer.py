"""cbfpy (JAX) on the UAV baseline CLF-CBF step, at its fastest, with its two QP back-ends.

cbfpy builds the QP itself from the configuration below: the UAV dynamics f, g (no wind),
the four box barriers through `h_2` (relative degree 2) with `alpha(h) = alpha_2(h) = 4 h`,
which gives its row b'' + 8 b' + 16 b >= 0 (k0 = 16, k1 = 8), the cost
1/2 |u|^2 + m/2 delta^2 (H = I, clf_relaxation_penalty = m = 0.01), all by JAX autodiff
inside one jitted `controller(z, z_des)` call.

drcbf's path-following CLF (25)-(28) has no cbfpy form short of reimplementing it in JAX.
Its row at each state is passed in instead: `V_1(z, z_des) = p0 psi + p1 theta' + p2` with
gamma(V) = V and (p0, p1, p2) in `z_des`, chosen so that cbfpy's CLF row
LgV u - delta <= -LfV - gamma(V) is drcbf's `gain . u - delta <= bound` at that state (LfV
is 0: f has no psi or theta' component).

The configuration (the fastest found, `cbfpy_causes.py` measures each part of it):

- `CLFCBF.from_config` with `relax_qp=True`, `backend="elastiqp"`, `solver_tol=1e-8`, and
  every constraint's L1 relaxation penalty 1e6, the CLF row's included (cbfpy's rule would
  give the CLF row `clf_relaxation_penalty = m = 0.01`: where drcbf's CLF slack delta
  exceeds 0.01 / m = 1, the elastic slack would then take over from delta and the input
  would differ from drcbf's; with 1e6 the elastic slacks stay zero on every state here, so
  the elastic QP has the hard QP's solution);
- `cbfpy + qpax`: `relax_qp=False`, the hard-constrained QP solved by qpax's interior point
  method (`qpax.solve_qp`) to `solver_tol=1e-8`;
- one `jax.jit(ctl.controller)` call per state, waited on with `block_until_ready`; the
  state `z` and `z_des` are handed over as float64 NumPy arrays made before the timing (as
  a control loop holds its state), the result is left as the JAX array it is (turned into
  numbers after the timing, for the agreement check);
- batched (`jax.vmap`): `jax.jit(jax.vmap(ctl.controller))` over all the states at once
  (and over the trajectory and the uniform states each on their own), time per state;
- run with `JAX_ENABLE_X64=1`, `JAX_PLATFORMS=cpu`, XLA's multi-threaded Eigen off
  (`XLA_FLAGS=--xla_cpu_multi_thread_eigen=false`), one BLAS/OMP thread (run.sh).
"""

import numpy as np

PENALTY = 1e6  # every constraint's L1 relaxation penalty (elastiqp)
SOLVER_TOL = 1e-8


def build(data, backend="elastiqp", relax=True, cbf_penalty=PENALTY, clf_row_penalty=PENALTY):
    """The cbfpy `CLFCBF` of the UAV baseline step (see the module's text).

    `clf_row_penalty=None` keeps cbfpy's own rule for the CLF row's L1 penalty
    (`clf_relaxation_penalty`, the quadratic weight m of delta).
    """
    import jax
    import jax.numpy as jnp
    from cbfpy import CLFCBF, CLFCBFConfig

    jax.config.update("jax_enable_x64", True)
    p = data["parameters"]
    va, xb, yb, m = p["va"], p["xb"], p["yb"], p["slack_weight"]

    class UavConfig(CLFCBFConfig):
        def __init__(self):
            super().__init__(n=5, m=2, relax_qp=relax, clf_relaxation_penalty=m,
                             cbf_relaxation_penalty=cbf_penalty, solver_tol=SOLVER_TOL,
                             backend=backend)
            if relax and clf_row_penalty is not None:
                # rows: the CLF row first, then the four barriers (cbfpy's G_qp)
                self.constraint_relaxation_penalties = (
                    (float(clf_row_penalty),) * self.num_clf + (float(cbf_penalty),) * self.num_cbf)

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

    return CLFCBF.from_config(UavConfig())


def z_des(state):
    """The affine stand-in V's coefficients whose row is drcbf's CLF row at the state."""
    x, gain, bound = state["x"], state["clf_gain"], state["clf_bound"]
    return np.array([gain[0], gain[1], -bound - gain[0] * x[2] - gain[1] * x[4], 0.0, 0.0])


def prepare(state):
    """The arguments of one call, made before the timing: float64 NumPy arrays."""
    return np.array(state["x"], dtype=np.float64), z_des(state)


def _per_call(backend, relax):
    def make(data, asm):
        import jax

        controller = jax.jit(build(data, backend, relax).controller)

        def step(z, zd):
            return controller(z, zd).block_until_ready()

        return {"step": step, "prepare": prepare}

    return make


def _batched(backend, relax):
    def make(data, asm):
        import jax

        solve = jax.jit(jax.vmap(build(data, backend, relax).controller))

        def prepare_all(states):
            args = [prepare(s) for s in states]
            return np.stack([a[0] for a in args]), np.stack([a[1] for a in args])

        def call(z, zd):
            return solve(z, zd).block_until_ready()

        return {"prepare": prepare_all, "solve": call}

    return make


ONE = "rows by JAX autodiff + QP, one jax.jit(controller) call per state"
ALL = "rows by JAX autodiff + QP, jax.jit(jax.vmap(controller)), all states in one call"
PEERS = [
    ("cbfpy + elastiqp", _per_call("elastiqp", True), ONE + " (penalties 1e6)"),
    ("cbfpy + qpax", _per_call("qpax", False), ONE + " (hard QP)"),
]
BATCHED = [
    ("cbfpy + elastiqp, vmap", _batched("elastiqp", True), ALL + " (penalties 1e6)"),
    ("cbfpy + qpax, vmap", _batched("qpax", False), ALL + " (hard QP)"),
]
