"""The guide's unicycle (``drcbf::guide``), declared as Python text, gives the Rust
guide's record: the same declaration, controller, policy and gust run from Rust by
``examples/python_reference.rs``."""

import csv
import math
import pathlib

import drcbf


def go_to_goal(t, x):
    # `math` calls the C library as Rust's f64 methods do (numpy's ufuncs may not).
    return 2.0 * math.sin(math.atan2(0.0 - x[1], 4.0 - x[0]) - x[2])


def run_guide(controller):
    gust = drcbf.Disturbance({"wx": [(0.2, 0.5, 0.0)], "wy": [(-0.15, 0.7, 1.0)]}, orders=2)
    return drcbf.simulate(controller, [-1.0, 0.4, 0.0], 7.0, disturbance=gust, policy=go_to_goal)


def read_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def test_installed_package_is_tested():
    source = pathlib.Path(__file__).resolve().parents[1] / "python" / "drcbf"
    assert source not in pathlib.Path(drcbf.__file__).resolve().parents


def test_guide_record_matches_rust_to_1e_12(guide_controller, reference_dir):
    rec = run_guide(guide_controller)
    header, rows = read_csv(reference_dir / "guide_unicycle.csv")
    assert header == rec.columns
    assert len(rows) == len(rec) == 701
    compared = 0
    for k, name in enumerate(header):
        # Empty columns: no CLF, no fallback, no alarm in the guide's run.
        if name in ("clf", "fallback", "on_alarm"):
            assert all(r[k] == "" for r in rows), name
            continue
        want = [float(r[k]) for r in rows]
        got = rec[name]
        assert len(got) == len(want)
        for i, (a, b) in enumerate(zip(got, want)):
            assert abs(float(a) - b) <= 1e-12 * max(1.0, abs(b)), f"{name}[{i}]: {a} vs {b}"
            compared += 1
    assert compared == 701 * (len(header) - 3)
    # The guide's own assertions.
    s = rec.summary()
    assert s["min_barrier"] > 0.0 and s["qp_failures"] == 0
    assert rec["px"][-1] > 3.0


def test_guide_csv_is_the_rust_csv_byte_for_byte(guide_controller, reference_dir, tmp_path):
    rec = run_guide(guide_controller)
    rec.to_csv(tmp_path / "guide.csv")
    assert (tmp_path / "guide.csv").read_bytes() == (reference_dir / "guide_unicycle.csv").read_bytes()
