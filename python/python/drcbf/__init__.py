"""Disturbance-rejection control barrier functions (DRCBF) in Python.

A thin layer over the Rust library ``drcbf``: declare a control-affine system
``x' = f(x) + g(x) u + d`` with named disturbances as text (the grammar of the Rust
``drcbf::system!`` macro), build a controller by name, run it step by step, simulate the
closed loop, or run a verification campaign. Arrays go in and come out as NumPy arrays.

>>> import drcbf
>>> sys = drcbf.System('''
...     pub struct Unicycle {
...         params { v: f64 = 1.0, xo: f64 = 2.0, yo: f64 = 0.0, r: f64 = 0.5 }
...         states { px, py, th }
...         inputs { omega }
...         disturbances { wx -> px, wy -> py }
...         dynamics {
...             dot(px) = v * th.cos() + wx;
...             dot(py) = v * th.sin() + wy;
...             dot(th) = omega;
...         }
...         barriers { obstacle = (px - xo).powi(2) + (py - yo).powi(2) - r * r; }
...     }''')
>>> wind = {"bounds": [0.2, 0.2, 0.2], "poles": [-20.0, -30.0]}
>>> ctl = drcbf.Controller(sys, barriers={"obstacle": [2.0, 2.0]}, source="observers",
...                        disturbances={"wx": wind, "wy": wind},
...                        input_bounds={"omega": (-3.0, 3.0)}, sample_time=0.01)
>>> rec = drcbf.simulate(ctl, [-1.0, 0.4, 0.0], 7.0,
...                      disturbance={"wx": [(0.2, 0.5, 0.0)], "wy": [(-0.15, 0.7, 1.0)]},
...                      policy=lambda t, x: 0.0)
>>> rec.summary()["min_barrier"] > 0
True

Every error is a subclass of ``DrcbfError`` (``DeclarationError``, ``ParameterError``,
``UnknownNameError``, ``BuildError``, ``ControlError``, ``SimulationError``,
``CampaignError``, ``ShapeError``) carrying the Rust library's message.
"""

from ._drcbf import (
    DEFAULT_CASCADE_POLE,
    DEFAULT_SAMPLE_TIME,
    BarrierRow,
    BuildError,
    CampaignError,
    ControlError,
    Controller,
    DeclarationError,
    Disturbance,
    DrcbfError,
    IssClf,
    ParameterError,
    PathFollowingClf,
    Record,
    ShapeError,
    SimulationError,
    StepResult,
    System,
    UnknownNameError,
    __version__,
    campaign,
    simulate,
)

__all__ = [
    "DEFAULT_CASCADE_POLE",
    "DEFAULT_SAMPLE_TIME",
    "BarrierRow",
    "BuildError",
    "CampaignError",
    "ControlError",
    "Controller",
    "DeclarationError",
    "Disturbance",
    "DrcbfError",
    "IssClf",
    "ParameterError",
    "PathFollowingClf",
    "Record",
    "ShapeError",
    "SimulationError",
    "StepResult",
    "System",
    "UnknownNameError",
    "__version__",
    "campaign",
    "simulate",
]
