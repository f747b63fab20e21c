"""One options type for both models: every option is taken or refused by name, never dropped.

No solve here: the refusals happen before any build, and the acceptances are checked on the
resolved options (the solves that use them run in test_seam.py and test_ocp.py).
"""

from __future__ import annotations

import math

import pytest

import bimanual as bm
from bimanual import grip_models
from bimanual.errors import InputError
from bimanual.models import MODELS, model_of
from bimanual.ocp import planar_options
from bimanual.options import (
    OPTION_NAMES,
    PLANAR,
    SPATIAL,
    OcpOptions,
    check_nodes,
    default_substeps,
    support_table,
)
from bimanual.spatial.ocp import spatial_options

# a value of each option that differs from both models' defaults (None: not given)
OTHER_VALUE = {
    "nodes": 37,
    "solver": "fatrop",
    "substeps": 3,
    "fn_min": 1.5,
    "cop_limit": False,
    "joint_limits": False,
    "torque_limit": 42.0,
    "tolerance": 1e-6,
    "max_iterations": 77,
    "hessian": "limited-memory",
    "compile": False,
    "print_level": 3,
    "velocity_limits": False,
    "torque_limits": False,
    "expand": True,
    "hold_level": False,
    "contact": "polyhedral",
    "friction_facets": 12,
    "derivatives": "ad",
    "grip": "margin",
    "safety_margin": 0.2,
    "reaction_time": 0.2,
    "slip_probability": 0.05,
    "noise_cv": 0.2,
    "timing_error": 0.0,
    "grip_offset": 3.0,
    "grip_gain": 1.5,
    "viscosity": (0.1, 0.2),
    "arm_weights": (2.0, 1.0),
}
# a grip model's parameter is given with its grip model (alone it is refused by name)
GRIP_OF = {p.name: grip for grip, ps in grip_models.PARAMETERS.items() for p in ps}


def given_alone(name: str) -> OcpOptions:
    """``OcpOptions`` with option ``name`` at its other value (and its grip model, if any)."""
    extra = {"grip": GRIP_OF[name]} if name in GRIP_OF else {}
    return OcpOptions(**{name: OTHER_VALUE[name]}, **extra)


def test_the_table_names_every_option_once():
    assert set(OTHER_VALUE) == set(OPTION_NAMES)
    assert set(PLANAR.defaults) <= set(OPTION_NAMES) and set(SPATIAL.defaults) <= set(OPTION_NAMES)
    assert all(name in support_table() for name in OPTION_NAMES)


@pytest.mark.parametrize("name", OPTION_NAMES)
def test_the_planar_model_takes_or_refuses_each_option_by_name(name):
    given = given_alone(name)
    if name not in PLANAR.defaults:
        with pytest.raises(InputError) as error:
            planar_options(given)
        assert f"option {name}=" in str(error.value) and "planar model" in str(error.value)
        return
    if name == "solver":  # fatrop: the Hessian not given becomes fatrop's own, the exact one
        resolved = planar_options(given)
        assert resolved.solver == "fatrop" and resolved.hessian == "exact"
        return
    assert getattr(planar_options(given), name) == OTHER_VALUE[name]


@pytest.mark.parametrize("name", OPTION_NAMES)
def test_the_3d_model_takes_or_refuses_each_option_by_name(name):
    given = given_alone(name)
    if name == "solver":  # fatrop is the planar model's only
        with pytest.raises(InputError) as error:
            spatial_options(given)
        assert "option solver='fatrop'" in str(error.value) and "3-D model" in str(error.value)
        return
    resolved = spatial_options(given)
    assert getattr(resolved, name) == OTHER_VALUE[name]


def test_defaults_are_each_models_own_and_not_given_means_default():
    planar, spatial = planar_options(None), spatial_options(None)
    assert (planar.nodes, planar.max_iterations, planar.compile) == (100, 500, "auto")
    assert (spatial.nodes, spatial.max_iterations, spatial.compile) == (50, 1000, True)
    assert spatial.derivatives == "implicit" and spatial.contact == "rays"
    assert OcpOptions().given() == {}
    assert planar.velocity_limits is None  # a 3-D option stays not given in a planar solve


def test_combinations_a_model_cannot_take_are_refused():
    with pytest.raises(
        InputError,
        match="hessian='gauss-newton' is not supported by the planar model with solver='fatrop'",
    ):
        planar_options(OcpOptions(solver="fatrop", hessian="gauss-newton"))
    with pytest.raises(InputError, match="needs derivatives='ad'"):
        spatial_options(OcpOptions(hessian="exact", derivatives="implicit"))
    assert spatial_options(OcpOptions(hessian="exact")).derivatives == "ad"
    assert spatial_options(OcpOptions(compile="auto")).compile is True


@pytest.mark.parametrize(
    "values, message",
    [
        ({"nodes": 9}, "nodes must be an integer >= 10 and <= 2000, got 9"),
        ({"nodes": 2001}, "nodes must be an integer >= 10 and <= 2000"),
        ({"nodes": True}, "nodes must be an integer"),
        ({"substeps": 0}, "substeps must be a positive integer"),
        ({"fn_min": -1.0}, "fn_min must be >= 0 N"),
        ({"fn_min": math.nan}, "fn_min must be >= 0 N"),
        ({"torque_limit": 0.0}, "torque_limit must be positive"),
        ({"tolerance": math.inf}, "tolerance must be positive"),
        ({"cop_limit": "yes"}, "cop_limit must be True or False"),
        ({"compile": 1}, "compile must be True, False or 'auto'"),
        ({"friction_facets": 3}, "friction_facets must be an integer in [4, 32]"),
        ({"contact": "glue"}, "contact must be one of"),
        ({"print_level": 13}, "print_level must be an integer in [0, 12]"),
        ({"nodes": 1000, "substeps": 21}, "RK4 steps is more than 20000"),
    ],
)
def test_bad_values_are_refused_with_their_name(values, message):
    with pytest.raises(InputError) as error:
        OcpOptions(**values)
    assert message in str(error.value)


def test_merging_single_values_and_their_conflicts():
    options = OcpOptions(nodes=50)
    assert options.merged({"fn_min": 2.0}).given() == {"nodes": 50, "fn_min": 2.0}
    assert options.merged({"nodes": 50}).nodes == 50  # the same value twice is no conflict
    with pytest.raises(InputError, match="nodes=60 conflicts with options.nodes=50"):
        options.merged({"nodes": 60})
    with pytest.raises(InputError, match=r"unknown option\(s\) nodez"):
        options.merged({"nodez": 60})


def test_one_rule_for_nodes_and_substeps():
    """check_nodes is the rule of OcpOptions and of sweep specs; the substeps keep each RK4
    step at most 0.01 s: ceil(T / (N 0.01)) by hand."""
    assert check_nodes(10) == 10
    with pytest.raises(InputError, match="sweep spec: nodes must be an integer >= 10 and <= 2000"):
        bm.SweepSpec(motions=["1-3"], nodes=5)
    assert [default_substeps(t, 100) for t in (0.5, 1.0, 1.001, 2.0, 2.5)] == [1, 1, 2, 2, 3]
    assert default_substeps(1.0, 10) == 10


def test_systems_find_their_model_and_anything_else_is_refused(system):
    assert model_of(system) is MODELS["planar"]
    assert MODELS["spatial"].options is SPATIAL
    with pytest.raises(InputError, match="system must be a BimanualSystem or a SpatialSystem"):
        bm.solve("a system", bm.Task.between_targets(1, 3))
    with pytest.raises(InputError, match="system must be a BimanualSystem or a SpatialSystem"):
        bm.distribute(object(), None)


def test_a_distribution_option_the_model_does_not_take_is_named(system):
    """bm.distribute hands the options to the model's function; one it does not take is an
    InputError naming it and the model (the 3-D one takes no facets)."""
    from bimanual.models import Model

    model = MODELS["spatial"]
    with pytest.raises(InputError) as error:
        model.call("distribute", None, None, facets=16)
    assert "option facets=16 is not supported by the 3-D model's distribute" in str(error.value)
    assert isinstance(model, Model)
