"""Shared fixtures of the drcbf Python tests.

The tests run against the installed package (``pip install ./python``), never the source
tree. The Rust numbers they compare with come from the example
``python/examples/python_reference.rs``: from ``$DRCBF_REFERENCE_DIR`` when CI generated
them, else generated here with cargo into a temporary folder.
"""

import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]

UNICYCLE = """
pub struct Unicycle {
    params { v: f64 = 1.0, xo: f64 = 2.0, yo: f64 = 0.0, r: f64 = 0.5 }
    states { px, py, th }
    inputs { omega }
    disturbances { wx -> px, wy -> py }
    dynamics {
        dot(px) = v * th.cos() + wx;
        dot(py) = v * th.sin() + wy;
        dot(th) = omega;
    }
    barriers { obstacle = (px - xo).powi(2) + (py - yo).powi(2) - r * r; }
}
"""


@pytest.fixture(scope="session")
def reference_dir(tmp_path_factory):
    given = os.environ.get("DRCBF_REFERENCE_DIR")
    if given:
        path = pathlib.Path(given)
        assert (path / "guide_unicycle.csv").is_file(), f"{path} holds no reference files"
        return path
    out = tmp_path_factory.mktemp("reference")
    subprocess.run(
        ["cargo", "run", "-q", "-p", "drcbf-python", "--example", "python_reference", "--", str(out)],
        cwd=ROOT,
        check=True,
    )
    return out


@pytest.fixture
def unicycle():
    import drcbf

    return drcbf.System(UNICYCLE)


@pytest.fixture
def guide_controller(unicycle):
    import drcbf

    wind = {"bounds": [0.2, 0.2, 0.2], "poles": [-20.0, -30.0]}
    return drcbf.Controller(
        unicycle,
        barriers={"obstacle": [2.0, 2.0]},
        source="observers",
        disturbances={"wx": wind, "wy": wind},
        input_bounds={"omega": (-3.0, 3.0)},
        sample_time=0.01,
    )
