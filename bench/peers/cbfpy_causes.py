"""Why the earlier harness timed cbfpy several times slower: each suspected cause alone.

    python cbfpy_causes.py STATES.json           (run.sh's environment; pin it with taskset)

Starts from the fastest configuration (cbfpy_peer.py: elastiqp, every L1 penalty 1e6,
`jax.jit(ctl.controller)`, float64 NumPy arrays made before the timing, the result left as
a JAX array, 300 warm-up calls, run.sh's thread settings) and changes one thing at a time:

- jit: cbfpy's own `@jax.jit` on `CLFCBF.controller` called as `ctl.controller` (what the
  earlier harness called), and no jit at all (the undecorated function, op by op; on the
  first 30 states);
- host/device conversions per call: the earlier harness's `jnp.asarray(x)` of the state's
  Python list and `jnp.asarray(z_des)` of a NumPy array, each alone; `np.asarray` of the
  result; `jax.device_put` of the inputs before the timing (device arrays handed over);
- the penalties: the earlier 1e8 on the barriers with cbfpy's rule for the CLF row
  (`clf_relaxation_penalty = 0.01`), 1e8 on every row, 1e6 on the barriers with 0.01 on
  the CLF row; with the mean number of elastiqp iterations (all states through
  `elastiqp.jax.solve` on cbfpy's own QP data, vmapped) and the agreement with drcbf;
- keeping every call's result alive as a JAX array until the pass ends (not done by the
  earlier harness, but by a first version of this one);
- the warm-up: none, and a whole pass over the states (the earlier harness's);
- the thread and platform settings (each in a child process with the setting removed from
  its environment): XLA's multi-threaded Eigen, one BLAS/OMP thread, all three, and
  `JAX_PLATFORMS=cpu`;
- and the earlier harness as it was (1e8 and 0.01, `ctl.controller`, both conversions in,
  `np.asarray` out, a whole pass of warm-up), and the same with only the conversions
  removed.

Every variant runs over all the states once a round (one call each, in state order, timed
by time.perf_counter_ns; the no-jit one over its 30), the variants in turn, for `--rounds`
rounds (default 3, so that a change of the machine's load falls on every variant alike);
each number is the median over the rounds. Prints a Markdown table.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

import cbfpy_peer

TOL = 1e-6


def disagreements(out, states):
    n = 0
    for u, s in zip(out, states):
        d = max(abs(u[0] - s["z"][0]), abs(u[1] - s["z"][1]))
        n += not (d <= TOL * max(1.0, abs(s["z"][0])))
    return n


def timed(call, args, warm):
    for i in range(warm):
        call(*args[i % len(args)])
    times, out = [], np.full((len(args), 2), np.nan)
    clock = time.perf_counter_ns
    for i, a in enumerate(args):
        t0 = clock()
        u = call(*a)
        t1 = clock()
        times.append((t1 - t0) * 1e-3)
        out[i] = np.asarray(u, dtype=float).ravel()[:2]  # the JAX array is dropped here
        u = None
    return times, out


def summary(times, states):
    def med(ts):
        ts = sorted(ts)
        return ts[len(ts) // 2]

    by = {}
    for t, s in zip(times, states):
        by.setdefault(s["origin"], []).append(t)
    return {"median": med(times), "mean": sum(times) / len(times),
            **{o: med(ts) for o, ts in by.items()}}


def variants(data, states):
    """(name, what changes, controller builder key, call maker, argument kind, warm-up)."""
    import jax
    import jax.numpy as jnp

    ctls = {}

    def ctl(key):
        if key not in ctls:
            cbf, clf = key
            ctls[key] = cbfpy_peer.build(data, "elastiqp", True, cbf, clf)
        return ctls[key]

    fast = (1e6, 1e6)
    old = (1e8, None)
    prepared = [cbfpy_peer.prepare(s) for s in states]
    lists = [(s["x"], cbfpy_peer.z_des(s)) for s in states]
    n = len(states)

    def jitted(key):
        f = jax.jit(ctl(key).controller)
        return lambda z, zd: f(z, zd).block_until_ready()

    def own_jit(key):
        c = ctl(key)
        return lambda z, zd: c.controller(z, zd).block_until_ready()

    def old_harness(key):
        c = ctl(key)
        return lambda x, zd: np.asarray(
            c.controller(jnp.asarray(x), jnp.asarray(zd)).block_until_ready())

    def no_jit(key):
        c = ctl(key)
        f = type(c).controller.__wrapped__
        return lambda z, zd: f(c, z, zd).block_until_ready()

    def f_then(key, wrap_in=None, out=None):
        f = jax.jit(ctl(key).controller)
        wz, wd = wrap_in or (None, None)

        def call(z, zd):
            if wz:
                z = wz(z)
            if wd:
                zd = wd(zd)
            u = f(z, zd).block_until_ready()
            return out(u) if out else u

        return call

    def kept(key):
        f = jax.jit(ctl(key).controller)
        alive = []

        def call(z, zd):
            if len(alive) == n:
                alive.clear()
            u = f(z, zd).block_until_ready()
            alive.append(u)
            return u

        return call

    device = [(jax.device_put(z), jax.device_put(zd)) for z, zd in prepared]
    return [
        ("fast configuration", "-", jitted(fast), prepared, 300),
        ("jit: cbfpy's own", "`ctl.controller` (cbfpy's `@jax.jit` on the method) instead of "
         "`jax.jit(ctl.controller)`", own_jit(fast), prepared, 300),
        ("jit: none", "the undecorated `controller`, op by op (the first 30 states)",
         no_jit(fast), prepared[:30], 3),
        ("in: jnp.asarray(x list)", "`jnp.asarray` of the state's Python list in the call",
         f_then(fast, (jnp.asarray, None)), lists, 300),
        ("in: jnp.asarray(z_des)", "`jnp.asarray` of the NumPy `z_des` in the call",
         f_then(fast, (None, jnp.asarray)), prepared, 300),
        ("out: np.asarray(u)", "`np.asarray` of the result in the call",
         f_then(fast, None, np.asarray), prepared, 300),
        ("in: device arrays", "inputs `jax.device_put` before the timing", jitted(fast), device,
         300),
        ("results kept", "every result of the pass kept alive as a JAX array (up to "
         f"{n})", kept(fast), prepared, 300),
        ("penalties 1e8 + CLF 0.01", "1e8 on the barriers, cbfpy's 0.01 on the CLF row (earlier)",
         jitted(old), prepared, 300),
        ("penalties 1e8", "1e8 on every row", jitted((1e8, 1e8)), prepared, 300),
        ("penalties 1e6 + CLF 0.01", "1e6 on the barriers, 0.01 on the CLF row",
         jitted((1e6, None)), prepared, 300),
        ("warm-up: none", "no warm-up call (the first call compiles)", jitted(fast), prepared, 0),
        ("warm-up: a whole pass", f"{n} warm-up calls (the earlier harness's)", jitted(fast),
         prepared, n),
        ("earlier harness", "all of the earlier: 1e8 + CLF 0.01, `ctl.controller`, "
         "`jnp.asarray` of both inputs, `np.asarray` out, a whole pass of warm-up",
         old_harness(old), lists, n),
        ("earlier harness, no conversions", "the earlier harness with prepared NumPy inputs "
         "and no `np.asarray` out", own_jit(old), prepared, n),
        ("fast configuration, again", "- (drift check)", jitted(fast), prepared, 300),
    ], ctl


def iterations(ctl, states):
    """Mean elastiqp iterations over the states on cbfpy's own QP data."""
    import jax
    import jax.numpy as jnp
    import elastiqp.jax

    def iters(z, zd):
        p, q, _, _, g, h = ctl.qp_data(z, zd)
        r = elastiqp.jax.solve(p, q, g, h, penalty=jnp.asarray(ctl.constraint_relaxation_penalties),
                               eps_abs=ctl.solver_tol)
        return r.iters

    args = [cbfpy_peer.prepare(s) for s in states]
    z = np.stack([a[0] for a in args])
    zd = np.stack([a[1] for a in args])
    return float(np.mean(np.asarray(jax.jit(jax.vmap(iters))(z, zd))))


THREADS = [
    ("threads: multi-threaded Eigen", "`XLA_FLAGS` unset (XLA's multi-threaded Eigen on)",
     ["XLA_FLAGS"]),
    ("threads: BLAS/OMP", "`OPENBLAS_NUM_THREADS`, `OMP_NUM_THREADS` unset",
     ["OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"]),
    ("threads: none set", "all three unset", ["XLA_FLAGS", "OPENBLAS_NUM_THREADS",
                                              "OMP_NUM_THREADS"]),
    ("platform", "`JAX_PLATFORMS` unset", ["JAX_PLATFORMS"]),
]


def child(data, states):
    """The fast configuration alone, as one JSON line (run in a child process)."""
    import jax

    f = jax.jit(cbfpy_peer.build(data).controller)
    times, out = timed(lambda z, zd: f(z, zd).block_until_ready(),
                       [cbfpy_peer.prepare(s) for s in states], 300)
    print(json.dumps({**summary(times, states), "disagree": disagreements(out, states)}))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("states")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    with open(args.states) as f:
        data = json.load(f)
    states = data["states"]
    if args.child:
        child(data, states)
        return
    table, ctl = variants(data, states)
    rounds = {name: [] for name, *_ in table}
    rounds.update({name: [] for name, *_ in THREADS})
    disagree = {}
    for r in range(args.rounds):
        for name, what, call, arg, warm in table:
            times, out = timed(call, arg, warm)
            sub = states[:len(arg)]
            rounds[name].append(summary(times, sub))
            disagree[name] = disagreements(out, sub)
        for name, what, unset in THREADS:
            env = {k: v for k, v in os.environ.items() if k not in unset}
            res = subprocess.run([sys.executable, __file__, args.states, "--child"], env=env,
                                 capture_output=True, text=True, check=True)
            got = json.loads(res.stdout.strip().splitlines()[-1])
            disagree[name] = got.pop("disagree")
            rounds[name].append(got)
        print(f"done: round {r + 1}", file=sys.stderr)
    iters = {k: iterations(ctl(k), states)
             for k in [(1e6, 1e6), (1e8, None), (1e8, 1e8), (1e6, None)]}

    def med(vals):
        vals = sorted(vals)
        return vals[len(vals) // 2]

    whats = {name: what for name, what, *_ in table}
    whats.update({name: what for name, what, _ in THREADS})
    origins = list(dict.fromkeys(s["origin"] for s in states))
    keys = ["median", *origins, "mean"]
    rows = {name: {k: med([x.get(k, float("nan")) for x in rs]) for k in keys}
            for name, rs in rounds.items()}
    base = rows["fast configuration"]["median"]
    print(f"\n{len(states)} states; one call per state, in state order; {args.rounds} rounds "
          "through every variant in turn, each number the median over the rounds; the fast "
          f"configuration's median {base:.2f} us")
    print("| variant | what changes from the fast configuration | median (us) | "
          + " | ".join(f"median {o} (us)" for o in origins)
          + " | mean (us) | median / fast | disagreements > 1e-6 | medians of the rounds (us) |")
    print("|---|---|---|" + "---|" * len(origins) + "---|---|---|---|")
    for name, r in rows.items():
        split = " | ".join(f"{r[o]:.2f}" for o in origins)
        each = ", ".join(f"{x['median']:.1f}" for x in rounds[name])
        print(f"| {name} | {whats[name]} | {r['median']:.2f} | {split} | {r['mean']:.2f} | "
              f"{r['median'] / base:.2f} | {disagree[name]} | {each} |")
    label = lambda k: f"{k[1]:.0e}" if k[1] else "cbfpy's rule (0.01)"
    print("\nmean elastiqp iterations per state (cbfpy's QP data, all states): "
          + ", ".join(f"barriers {k[0]:.0e} / CLF row {label(k)}: {v:.2f}"
                      for k, v in iters.items()))


if __name__ == "__main__":
    main()
