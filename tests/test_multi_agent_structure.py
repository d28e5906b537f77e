"""The team diagram's wiring: no communication while tracking (docs/architecture.md, M = 3).

Checked on the built Diagram's connection map, by system and port names.
"""

import re
from collections import defaultdict

import pytest
from pydrake.systems.primitives import VectorLogSink

from tlqr_drake.diagrams.closed_loop import build_closed_loop
from tlqr_drake.core.scenario import load_scenario


@pytest.fixture(scope="module", params=["tlqr", "tlqr2", "mpc"])
def wiring(request):
    loop = build_closed_loop(load_scenario("three_cars"), request.param)
    edges = defaultdict(set)  # (destination, input port) -> {(source, output port)}
    for (dst, i), (src, o) in loop.diagram.connection_map().items():
        edges[(dst.get_name(), dst.get_input_port(i).get_name())].add(
            (src.get_name(), src.get_output_port(o).get_name()))
    return loop, edges


def test_one_robot_noise_source_and_controller_per_agent(wiring):
    loop, _ = wiring
    names = sorted(s.get_name() for s in loop.diagram.GetSystems())
    for kind in ("robot", "controller", "noise"):
        assert [n for n in names if re.fullmatch(kind + r"_\d+", n)] == [
            f"{kind}_{j}" for j in range(3)]
    assert names.count("coordinator") == names.count("running_cost") == 1
    assert names.count("replan_trigger") == 1


@pytest.mark.parametrize("j", range(3))
def test_each_controller_reads_only_its_robot_and_its_plan_slice(wiring, j):
    loop, edges = wiring
    controller = loop.controllers[j]
    ports = [controller.get_input_port(k).get_name()
             for k in range(controller.num_input_ports())]
    assert ports == ["state", "plan"]
    assert edges[(f"controller_{j}", "state")] == {(f"robot_{j}", "state")}
    assert edges[(f"controller_{j}", "plan")] == {("coordinator", f"agent_plan_{j}")}


@pytest.mark.parametrize("j", range(3))
def test_each_robot_is_driven_by_its_own_controller_and_noise(wiring, j):
    _, edges = wiring
    assert edges[(f"robot_{j}", "control")] == {(f"controller_{j}", "control")}
    assert edges[(f"robot_{j}", "actuator_noise")] == {(f"noise_gain_{j}", "actuator_noise")}
    assert edges[(f"noise_gain_{j}", "standard_noise")] == {(f"noise_{j}", "output")}


@pytest.mark.parametrize("j", range(3))
def test_each_plan_slice_goes_to_one_controller_only(wiring, j):
    _, edges = wiring
    readers = {dst for dst, sources in edges.items()
               if ("coordinator", f"agent_plan_{j}") in sources}
    assert readers == {(f"controller_{j}", "plan")}


def test_a_robot_state_reaches_only_its_controller_the_coordinator_the_cost_and_the_trigger(
        wiring):
    loop, edges = wiring
    loggers = {s.get_name() for s in loop.diagram.GetSystems()
               if isinstance(s, VectorLogSink)}
    for j in range(3):
        readers = {dst for (dst, _), sources in edges.items()
                   if (f"robot_{j}", "state") in sources} - loggers
        assert readers == {f"controller_{j}", "coordinator", "running_cost", "replan_trigger"}
        assert edges[("coordinator", f"agent_state_{j}")] == {(f"robot_{j}", "state")}
        assert edges[("replan_trigger", f"agent_state_{j}")] == {(f"robot_{j}", "state")}
