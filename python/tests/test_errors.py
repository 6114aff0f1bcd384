"""Every error case raises its own exception class with the library's message; nothing
crashes the interpreter."""

import math

import numpy as np
import pytest

import drcbf
from conftest import UNICYCLE

CLASSES = [
    drcbf.DeclarationError,
    drcbf.ParameterError,
    drcbf.UnknownNameError,
    drcbf.BuildError,
    drcbf.ControlError,
    drcbf.SimulationError,
    drcbf.CampaignError,
    drcbf.ShapeError,
]


def test_hierarchy():
    assert issubclass(drcbf.DrcbfError, Exception)
    for cls in CLASSES:
        assert issubclass(cls, drcbf.DrcbfError), cls
        assert cls.__module__ == "drcbf" and cls.__doc__
    assert len(set(CLASSES)) == len(CLASSES)
    for cls in (drcbf.DeclarationError, drcbf.ParameterError, drcbf.BuildError, drcbf.ShapeError):
        assert issubclass(cls, ValueError)
    assert issubclass(drcbf.UnknownNameError, LookupError)


# Declarations -------------------------------------------------------------------------


def test_unknown_name_in_a_declaration_has_line_and_column():
    text = "struct P {\n    states { x }\n    inputs { u }\n    dynamics { dot(x) = y + u; }\n}"
    with pytest.raises(drcbf.DeclarationError) as e:
        drcbf.System(text)
    assert (e.value.line, e.value.column) == (4, 25)
    assert e.value.kind == "Parse"
    d = e.value.diagnostics
    assert len(d) == 1 and d[0]["message"].startswith("unknown name `y`")
    assert d[0]["excerpt"] == "    dynamics { dot(x) = y + u; }" and d[0]["end_column"] == 26
    assert "4:25" in str(e.value)


def test_every_mistake_is_reported_in_order():
    text = (
        "struct P {\n"
        "    states { x, v }\n"
        "    inputs { u }\n"
        "    dynamics { dot(x) = v + a; dot(v) = u + b; }\n"
        "}"
    )
    with pytest.raises(drcbf.DeclarationError) as e:
        drcbf.System(text)
    line = text.splitlines()[3]
    positions = [(d["line"], d["column"]) for d in e.value.diagnostics]
    assert positions == [(4, line.index("a;") + 1), (4, line.index("b;") + 1)], e.value.diagnostics
    assert (e.value.line, e.value.column) == positions[0]


def test_syntax_error_and_input_times_input():
    with pytest.raises(drcbf.DeclarationError) as e:
        drcbf.System("struct C { states { x } inputs { u } dynamics { dot(x) = u * u; } }")
    assert e.value.line == 1 and e.value.column > 1
    with pytest.raises(drcbf.DeclarationError) as e:
        drcbf.System("struct C { states { x }\n  inputs { u }\n  dynamics { dot(x) = u }")
    assert e.value.line is not None


def test_non_finite_default_and_missing_file(tmp_path):
    with pytest.raises(drcbf.DeclarationError, match="`k`") as e:
        drcbf.System(
            "struct P { params { k: f64 = 1.0 / 0.0 } states { x } inputs { u } dynamics { dot(x) = k * u; } }"
        )
    assert e.value.kind == "NonFiniteDefault" and e.value.line is None and e.value.diagnostics == []
    missing = tmp_path / "nope.rs"
    with pytest.raises(drcbf.DeclarationError, match="nope.rs") as e:
        drcbf.System.from_file(missing)
    assert e.value.kind == "Io"


def test_from_file_reads_a_declaration(tmp_path):
    path = tmp_path / "unicycle.rs"
    path.write_text(UNICYCLE)
    sys = drcbf.System.from_file(str(path), params={"r": 0.25})
    assert sys.name == "Unicycle" and sys["r"] == 0.25


# Parameters ---------------------------------------------------------------------------


def test_parameter_errors(unicycle):
    with pytest.raises(drcbf.ParameterError, match=r"declares no parameter `m` \(declared: v, xo, yo, r\)"):
        unicycle.set_parameter("m", 1.0)
    with pytest.raises(drcbf.ParameterError, match="must be finite"):
        unicycle["v"] = math.nan
    with pytest.raises(drcbf.ParameterError, match="no parameter `q`"):
        unicycle["q"]
    with pytest.raises(drcbf.ParameterError):
        drcbf.System(UNICYCLE, params={"w": 1.0})
    with pytest.raises(drcbf.ShapeError):
        unicycle["v"] = "fast"
    assert unicycle["v"] == 1.0  # unchanged


# Names --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, what, name",
    [
        ({"barriers": {"obstacel": [2.0, 2.0]}}, "barrier", "obstacel"),
        ({"disturbances": {"wz": [0.1]}}, "disturbance", "wz"),
        ({"input_bounds": {"omeg": (-1.0, 1.0)}}, "input", "omeg"),
    ],
)
def test_unknown_names(unicycle, kwargs, what, name):
    with pytest.raises(drcbf.UnknownNameError) as e:
        drcbf.Controller(unicycle, **kwargs)
    assert (e.value.what, e.value.name) == (what, name)
    assert f"declares no {what} `{name}`" in str(e.value)
    assert e.value.declared


def test_unknown_record_column_and_disturbance_names(guide_controller):
    rec = drcbf.simulate(guide_controller, [-1.0, 0.4, 0.0], 0.1)
    with pytest.raises(drcbf.UnknownNameError, match="no column `pz`") as e:
        rec["pz"]
    assert "px" in e.value.declared
    with pytest.raises(drcbf.UnknownNameError):
        rec.barrier("px")
    with pytest.raises(drcbf.UnknownNameError):
        rec.disturbance("wz")
    with pytest.raises(drcbf.ShapeError):
        rec.disturbance("wx", 5)
    with pytest.raises(drcbf.UnknownNameError):
        drcbf.simulate(guide_controller, [-1.0, 0.4, 0.0], 0.1, disturbance={"wz": [(0.1, 1.0)]})
    with pytest.raises(drcbf.UnknownNameError):
        drcbf.simulate(
            guide_controller, [-1.0, 0.4, 0.0], 0.1, disturbance=drcbf.Disturbance(switch_off=("pz", ">=", 0.0))
        )


# Build --------------------------------------------------------------------------------


def wind():
    return {"bounds": [0.2, 0.2, 0.2], "poles": [-20.0, -30.0]}


@pytest.mark.parametrize(
    "kwargs, kind, words",
    [
        ({"barriers": {"obstacle": [2.0]}}, "PoleCount", "relative degree 2: it needs 2 cascade poles, 1 given"),
        ({"sample_time": -0.01}, "NotPositive", "`sample_time` = -0.01"),
        ({"sample_time": math.nan}, "NotPositive", "`sample_time`"),
        ({"default_pole": 0.0}, "NotPositive", "`default_pole`"),
        ({"source": "observers"}, "Estimate", "disturbance `wx`"),
        ({"disturbances": {"wx": wind(), "wy": wind()}}, "NoSourceChosen", "disturbance `wx` has settings but no source reads them"),
        ({"source": "worst_case", "disturbances": {"wx": [0.2], "wy": [0.2, 0.2]}}, "Estimate", "disturbance `wx`"),
        ({"source": "observers", "disturbances": {"wx": {"bounds": [0.2, -1.0, 0.2]}, "wy": wind()}}, "Estimate", "delta_1 = -1"),
        ({"input_bounds": {"omega": (3.0, -3.0)}}, "InputInterval", "input_bounds[omega]"),
        ({"source": "observer-ish"}, "UnknownOption", "`source`"),
        ({"fallback": "pray"}, "UnknownOption", "`fallback`"),
        ({"qp_backend": "osqp"}, "UnknownOption", "`qp_backend`"),
        ({"update": "sometimes"}, "UnknownOption", "`update`"),
        ({"disturbances": {"wx": {"bounds": [0.2], "pole": [-1.0]}}}, "UnknownKey", "unknown key `pole`"),
        ({"disturbances": {"wx": {"poles": [-1.0]}}}, "MissingBounds", "disturbances[wx]"),
        ({"qp_settings": {"check_tolerance": -1.0}}, "QpSettings", "qp_settings"),
        ({"qp_settings": {"tolerance": 1e-9}}, "UnknownKey", "unknown key `tolerance`"),
        ({"clf": drcbf.IssClf(rate=1.0, epsilon=1.0)}, "MissingSlackWeight", "`slack_weight`"),
        ({"slack_weight": 1.0}, "SlackWeightWithoutClf", "`slack_weight`"),
        ({"clf": drcbf.IssClf(rate=1.0, epsilon=1.0), "slack_weight": 1.0}, "NoLyapunov", "declares no Lyapunov function"),
        ({"clf": "iss", "slack_weight": 1.0}, "ClfType", "`clf`"),
        ({"barriers": ["obstacle"]}, "NotAMapping", "`barriers` must be a dict"),
    ],
)
def test_build_errors_name_the_setting(unicycle, kwargs, kind, words):
    with pytest.raises(drcbf.BuildError) as e:
        drcbf.Controller(unicycle, **kwargs)
    assert e.value.kind == kind, str(e.value)
    assert words in str(e.value)


def test_bad_poles_and_intersample(unicycle):
    with pytest.raises(drcbf.BuildError, match="obstacle"):
        drcbf.Controller(unicycle, barriers={"obstacle": [2.0, -1.0]})
    spec = {"bounds": [0.2, 0.2, 0.2], "intersample": {"rate": -1.0, "rate_slope": 1.0}}
    with pytest.raises(drcbf.BuildError, match="rate"):
        drcbf.Controller(unicycle, source="observers", update="zero_order_hold", disturbances={"wx": spec, "wy": spec})
    with pytest.raises(drcbf.BuildError, match="intersample"):
        drcbf.Controller(unicycle, source="observers", update="zero_order_hold", disturbances={"wx": wind(), "wy": wind()})


def test_bad_shapes_in_settings(unicycle):
    with pytest.raises(drcbf.ShapeError):
        drcbf.Controller(unicycle, barriers={"obstacle": [[2.0, 2.0]]})
    with pytest.raises(drcbf.ShapeError):
        drcbf.Controller(unicycle, input_bounds={"omega": (-1.0, 0.0, 1.0)})
    with pytest.raises(drcbf.ShapeError):
        drcbf.Controller(unicycle, barriers={"obstacle": "fast"})


# Control ------------------------------------------------------------------------------


def test_control_errors(guide_controller):
    ctl = guide_controller
    with pytest.raises(drcbf.ControlError, match="not started") as e:
        ctl.step(0.0, [-1.0, 0.4, 0.0])
    assert e.value.kind == "NotStarted"
    with pytest.raises(drcbf.ControlError, match="state `py` is not finite") as e:
        ctl.start(0.0, [-1.0, math.nan, 0.0])
    assert e.value.kind == "NonFiniteState"
    # Inside the obstacle: Theorem 2's start condition fails; the controller stays unstarted.
    with pytest.raises(drcbf.ControlError, match="obstacle") as e:
        ctl.start(0.0, [2.0, 0.1, 0.0])
    assert not ctl.started
    ctl.start(0.0, [-1.0, 0.4, 0.0])
    with pytest.raises(drcbf.ShapeError, match="`x` has 2 entries, 3 expected") as e:
        ctl.step(0.0, [-1.0, 0.4])
    assert (e.value.what, e.value.expected, e.value.got) == ("x", "3", "2")
    with pytest.raises(drcbf.ShapeError):
        ctl.step(0.0, np.zeros((3, 1)))
    with pytest.raises(drcbf.ShapeError):
        ctl.step(0.0, "abc")
    with pytest.raises(drcbf.ShapeError):
        ctl.step(0.0, [-1.0, 0.4, 0.0], u_ref=[1.0, 2.0])
    with pytest.raises(drcbf.ControlError, match="reference input `omega` is not finite") as e:
        ctl.step(0.0, [-1.0, 0.4, 0.0], u_ref=[math.inf])
    assert e.value.kind == "NonFiniteReference"
    with pytest.raises(drcbf.ControlError, match="state `th` is not finite"):
        ctl.step(0.0, [-1.0, 0.4, None])  # None is NaN to NumPy


def test_infeasible_start_names_the_rows(unicycle):
    # Heading straight at the obstacle, close to it, with the turn rate bounded to zero.
    ctl = drcbf.Controller(unicycle, barriers={"obstacle": [1.0, 1.0]}, input_bounds={"omega": (0.0, 0.0)})
    with pytest.raises(drcbf.ControlError) as e:
        ctl.start(0.0, [1.2, 0.0, 0.0])
    assert e.value.kind in ("InfeasibleAtStart", "Cascade"), str(e.value)
    assert "obstacle" in str(e.value)


def test_fallback_error_raises_on_an_infeasible_step(unicycle):
    ctl = drcbf.Controller(
        unicycle, barriers={"obstacle": [1.0, 1.0]}, input_bounds={"omega": (0.0, 0.0)}, fallback="error"
    )
    ctl.start(0.0, [-3.0, 0.0, 0.0])
    with pytest.raises(drcbf.ControlError, match="QP at t") as e:
        for k in range(1000):
            ctl.step(0.01 * k, [-3.0 + 0.01 * k, 0.0, 0.0])
    assert e.value.kind == "Qp"


# Simulation ---------------------------------------------------------------------------


def test_simulation_settings(guide_controller):
    x0 = [-1.0, 0.4, 0.0]
    with pytest.raises(drcbf.SimulationError, match="integrator_step") as e:
        drcbf.simulate(guide_controller, x0, 1.0, integrator_step=0.003)
    assert e.value.t is None and e.value.kind == "Setting"
    with pytest.raises(drcbf.SimulationError, match="horizon"):
        drcbf.simulate(guide_controller, x0, -1.0)
    with pytest.raises(drcbf.SimulationError):
        drcbf.simulate(guide_controller, x0, math.nan)
    with pytest.raises(drcbf.ShapeError):
        drcbf.simulate(guide_controller, [0.0, 0.0], 1.0)
    with pytest.raises(drcbf.SimulationError, match="finite"):
        drcbf.simulate(guide_controller, x0, 1.0, disturbance={"wx": [(math.nan, 1.0)]})
    with pytest.raises(drcbf.ShapeError):
        drcbf.simulate(guide_controller, x0, 1.0, disturbance={"wx": [(0.1, 1.0, 0.0, 5.0)]})
    with pytest.raises(drcbf.SimulationError, match="`disturbance`"):
        drcbf.simulate(guide_controller, x0, 1.0, disturbance=[0.1])
    with pytest.raises(drcbf.SimulationError, match="callable"):
        drcbf.simulate(guide_controller, x0, 1.0, policy=3)
    with pytest.raises(drcbf.SimulationError, match="comparison"):
        drcbf.Disturbance(switch_off=("px", ">", 0.0))
    with pytest.raises(drcbf.ControlError, match="obstacle"):
        # The start fails inside the obstacle: raised as the simulation's error, chained.
        try:
            drcbf.simulate(guide_controller, [2.0, 0.1, 0.0], 1.0)
        except drcbf.SimulationError as e:
            assert e.t == 0.0
            raise e.__cause__


class PolicyFailure(Exception):
    pass


def test_a_policy_exception_reaches_the_caller_unchanged(guide_controller):
    raised = []

    def policy(t, x):
        if t >= 0.5:
            e = PolicyFailure(f"at {t}")
            raised.append(e)
            raise e
        return [0.0]

    with pytest.raises(PolicyFailure) as e:
        drcbf.simulate(guide_controller, [-1.0, 0.4, 0.0], 2.0, policy=policy)
    assert e.value is raised[0] and len(raised) == 1
    # Other exception types too, and the traceback is the policy's.
    with pytest.raises(ZeroDivisionError):
        drcbf.simulate(guide_controller, [-1.0, 0.4, 0.0], 2.0, policy=lambda t, x: 1 / 0)
    with pytest.raises(KeyboardInterrupt):

        def interrupt(t, x):
            raise KeyboardInterrupt

        drcbf.simulate(guide_controller, [-1.0, 0.4, 0.0], 2.0, policy=interrupt)


def test_bad_policy_outputs(guide_controller):
    x0 = [-1.0, 0.4, 0.0]
    with pytest.raises(drcbf.ShapeError, match="policy"):
        drcbf.simulate(guide_controller, x0, 1.0, policy=lambda t, x: [0.0, 1.0])
    with pytest.raises(drcbf.ShapeError, match="policy"):
        drcbf.simulate(guide_controller, x0, 1.0, policy=lambda t, x: "left")
    with pytest.raises(drcbf.SimulationError, match="reference input `omega` is not finite") as e:
        drcbf.simulate(guide_controller, x0, 1.0, policy=lambda t, x: math.nan)
    assert isinstance(e.value.__cause__, drcbf.ControlError)
    assert e.value.__cause__.kind == "NonFiniteReference"
    with pytest.raises(TypeError):
        drcbf.simulate(guide_controller, x0, 1.0, policy=lambda: 0.0)


def test_a_policy_that_steps_its_own_controller_is_refused(guide_controller):
    def policy(t, x):
        guide_controller.step(t, x)
        return 0.0

    with pytest.raises(drcbf.ControlError, match="in use") as e:
        drcbf.simulate(guide_controller, [-1.0, 0.4, 0.0], 1.0, policy=policy)
    assert e.value.kind == "Busy"
    # Still usable afterwards.
    guide_controller.start(0.0, [-1.0, 0.4, 0.0])


def test_csv_to_an_unwritable_path(guide_controller, tmp_path):
    rec = drcbf.simulate(guide_controller, [-1.0, 0.4, 0.0], 0.1)
    with pytest.raises(drcbf.SimulationError):
        rec.to_csv(tmp_path / "missing" / "dir" / "rec.csv")
