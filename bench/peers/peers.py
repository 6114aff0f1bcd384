"""Side by side: the UAV baseline CLF-CBF step in other tools, on drcbf's states.

    python peers.py STATES.json [--passes N]

STATES.json is written by `cargo run --release --example peer_states` (see run.sh). For
every state each peer assembles the four barrier rows from the state (assemble.py), takes
the CLF row from the file, and solves the QP; one call of `step(x, gain, bound)` is timed
with time.perf_counter_ns, warm-up pass first, then N passes. Its input (u_psi, u_theta)
is compared with drcbf's solution in the file.

A peer whose package is missing, or that fails to set up, is skipped with a message.
"""

import argparse
import json
import math
import sys
import time

from assemble import Assembler

TOL = 1e-6


def peer_osqp(data, asm):
    import numpy as np
    import osqp
    import scipy.sparse as sp

    h = np.array(data["H"])
    # Dense patterns with explicit zeros, so that every state updates the same entries.
    p = sp.csc_matrix((np.array([h[0, 0], 0.0, h[1, 1], 0.0, 0.0, h[2, 2]]),
                       np.array([0, 0, 1, 0, 1, 2]), np.array([0, 1, 3, 6])), shape=(3, 3))
    a_pat = sp.csc_matrix(np.ones((5, 3)))
    a_buf = np.zeros((5, 3))
    b_buf = np.zeros(5)
    lower = np.full(5, -np.inf)
    solver = osqp.OSQP()
    solver.setup(P=p, q=np.zeros(3), A=a_pat, l=lower, u=np.full(5, 1e30),
                 eps_abs=1e-9, eps_rel=1e-9, polishing=True, warm_starting=True,
                 verbose=False, max_iter=20000)

    def step(x, gain, bound):
        asm.rows(x, gain, bound, a_buf, b_buf)
        solver.update(Ax=a_buf.ravel(order="F"), u=b_buf)
        res = solver.solve()
        return res.x

    return step


def peer_clarabel(data, asm):
    import numpy as np
    import clarabel
    import scipy.sparse as sp

    h = np.array(data["H"])
    p = sp.csc_matrix(np.diag(np.diag(h)))
    q = np.zeros(3)
    a_buf = np.zeros((5, 3))
    b_buf = np.zeros(5)
    cones = [clarabel.NonnegativeConeT(5)]
    settings = clarabel.DefaultSettings()
    settings.verbose = False

    def step(x, gain, bound):
        asm.rows(x, gain, bound, a_buf, b_buf)
        solver = clarabel.DefaultSolver(p, q, sp.csc_matrix(a_buf), b_buf, cones, settings)
        return solver.solve().x

    return step


def cvxpy_peer(solver_name):
    def make(data, asm):
        import numpy as np
        import cvxpy as cp

        h = np.array(data["H"])
        z = cp.Variable(3)
        a_par = cp.Parameter((5, 3))
        b_par = cp.Parameter(5)
        prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(z, h)), [a_par @ z <= b_par])
        if solver_name not in cp.installed_solvers():
            raise RuntimeError(f"cvxpy has no {solver_name}")
        a_buf = np.zeros((5, 3))
        b_buf = np.zeros(5)
        opts = {"CLARABEL": {}, "OSQP": {"eps_abs": 1e-9, "eps_rel": 1e-9, "polish": True}}

        def step(x, gain, bound):
            asm.rows(x, gain, bound, a_buf, b_buf)
            a_par.value = a_buf
            b_par.value = b_buf
            prob.solve(solver=solver_name, warm_start=True, **opts[solver_name])
            return z.value

        return step

    return make


def peer_casadi(data, asm):
    import numpy as np
    import casadi as ca

    h = np.array(data["H"])
    qp = ca.conic("S", "qpoases", {"h": ca.Sparsity.dense(3, 3), "a": ca.Sparsity.dense(5, 3)},
                  {"printLevel": "none", "error_on_fail": False})
    a_buf = np.zeros((5, 3))
    b_buf = np.zeros(5)
    g = np.zeros(3)
    lba = np.full(5, -np.inf)

    def step(x, gain, bound):
        asm.rows(x, gain, bound, a_buf, b_buf)
        res = qp(h=h, g=g, a=a_buf, lba=lba, uba=b_buf)
        return np.asarray(res["x"]).ravel()

    return step


def peer_qpax(data, asm):
    import numpy as np
    import jax
    import jax.numpy as jnp
    import qpax

    jax.config.update("jax_enable_x64", True)
    h = jnp.array(data["H"])
    q = jnp.zeros(3)
    a_eq = jnp.zeros((0, 3))
    b_eq = jnp.zeros(0)
    solve = jax.jit(lambda g, hh: qpax.solve_qp_primal(h, q, a_eq, b_eq, g, hh, solver_tol=1e-8))
    a_buf = np.zeros((5, 3))
    b_buf = np.zeros(5)

    def step(x, gain, bound):
        asm.rows(x, gain, bound, a_buf, b_buf)
        return np.asarray(solve(a_buf, b_buf).block_until_ready())

    return step


ROWS = "rows (assemble.py) + QP"
PEERS = [
    ("osqp", peer_osqp, ROWS + " (update of a set-up solver, warm start)"),
    ("clarabel (Python)", peer_clarabel, ROWS + " (new solver per step)"),
    ("cvxpy + CLARABEL", cvxpy_peer("CLARABEL"), ROWS + " (parameter update, solve)"),
    ("cvxpy + OSQP", cvxpy_peer("OSQP"), ROWS + " (parameter update, solve)"),
    ("casadi + qpOASES", peer_casadi, ROWS + " (conic call)"),
    ("qpax (JAX, jit)", peer_qpax, ROWS + " (jitted solve)"),
]


def quantiles(times):
    times = sorted(times)
    at = lambda q: times[int(round((len(times) - 1) * q))]
    return at(0.5), at(0.9)


def run_peer(step, states, passes):
    """Times `step` on every state (a warm-up pass, then `passes`); compares the last."""
    times = []
    worst, disagree, failed = 0.0, 0, 0
    for p in range(passes + 1):
        for s in states:
            x, gain, bound = s["x"], s["clf_gain"], s["clf_bound"]
            t0 = time.perf_counter_ns()
            z = step(x, gain, bound)
            t1 = time.perf_counter_ns()
            if p > 0:
                times.append((t1 - t0) * 1e-3)
            if p == passes:
                if z is None or any(not math.isfinite(float(v)) for v in z[:2]):
                    failed += 1
                    continue
                d = max(abs(float(z[0]) - s["z"][0]), abs(float(z[1]) - s["z"][1]))
                worst = max(worst, d)
                disagree += d > TOL * max(1.0, abs(s["z"][0]))
    med, p90 = quantiles(times)
    return med, p90, worst, disagree, failed


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("states")
    parser.add_argument("--passes", type=int, default=1)
    parser.add_argument("--only", default=None, help="comma-separated peer names")
    args = parser.parse_args()
    with open(args.states) as f:
        data = json.load(f)
    asm = Assembler(data["parameters"])
    states = data["states"]
    try:
        import cbfpy_peer

        PEERS.extend(cbfpy_peer.PEERS)
    except ImportError as err:
        print(f"skip: cbfpy ({err})")
    results = []
    for name, make, what in PEERS:
        if args.only and name not in args.only.split(","):
            continue
        try:
            step = make(data, asm)
        except Exception as err:  # a missing package or a failed setup: skip the peer
            print(f"skip: {name} ({type(err).__name__}: {err})")
            continue
        try:
            results.append((name, what, *run_peer(step, states, args.passes)))
        except Exception as err:  # a peer that fails while solving: skip it
            print(f"skip: {name} (failed while solving: {type(err).__name__}: {err})")
            continue
        print(f"done: {name}", file=sys.stderr)

    rust = data["timing"]
    ref = rust["drcbf baseline step"]["median_us"]
    ref_qp = rust["drcbf rows + dense QP"]["median_us"]
    n = len(states)
    print(f"\n{n} states, {args.passes} timed pass(es) per peer; drcbf: {data['passes']} passes")
    print("| tool | what is timed | median (us) | p90 (us) | median / drcbf baseline step "
          "| median / drcbf rows + dense QP | max abs diff of u vs drcbf | disagreements > 1e-6 |")
    print("|---|---|---|---|---|---|---|---|")
    for name, v in rust.items():
        what = "whole controller step" if "step" in name else "rows (closed form) + QP"
        print(f"| {name} | {what} | {v['median_us']:.2f} | {v['p90_us']:.2f} | "
              f"{v['median_us'] / ref:.2f} | {v['median_us'] / ref_qp:.2f} | - | - |")
    for name, what, med, p90, worst, disagree, failed in results:
        fail = f" ({failed} failed)" if failed else ""
        print(f"| {name} | {what} | {med:.2f} | {p90:.2f} | {med / ref:.1f} | "
              f"{med / ref_qp:.1f} | {worst:.1e} | {disagree} of {n}{fail} |")


if __name__ == "__main__":
    main()
