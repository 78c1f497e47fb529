"""The graph IR of the experiment specs: nodes, shapes, schedule, cost and serialisation."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import networkx as nx
import pytest

from conftest import EXAMPLES, SPECS, network_specs
from snnspec.ir.build import build_ir
from snnspec.ir.export import to_dot, to_json_dict, write_outputs


@pytest.fixture(scope="module")
def sma():
    return build_ir(str(SPECS / "sma.yaml"))


def test_every_network_spec_compiles() -> None:
    names = {p.name for p in network_specs()}
    assert {"sma.yaml", "sma_nonplastic.yaml", "sma_plastic.yaml", "sma_estimator.yaml", "rma.yaml",
            "triplet_stdp.yaml", "reward_stdp.yaml"} <= names
    for p in network_specs():
        ir = build_ir(str(p))
        assert ir.schedule


def test_sma_nodes_and_shapes(sma) -> None:
    pops = {p.name: p for p in sma.nodes("population")}
    assert {n: p.size for n, p in pops.items()} == {"h1": 512, "h2": 128, "h3": 64, "joints": 12}
    assert pops["joints"].role == "readout" and not pops["joints"].model.spiking
    assert all(pops[n].model.spiking for n in ("h1", "h2", "h3"))
    alpha = pops["h1"].params["alpha"].value
    assert alpha == pytest.approx(math.exp(-1 / 10))
    assert pops["h1"].params["v_th"].value == 1.0
    inp = sma.node("obs")
    assert inp.size == 48 and sum(f[1] for f in inp.fields) == 48
    projs = {e.name: e for e in sma.projections()}
    assert [(e.pre, e.post) for e in sma.projections()] == [(48, 512), (512, 128), (128, 64), (64, 12)]
    plastic = [e for e in projs.values() if e.plastic]
    assert [e.name for e in plastic] == ["plastic"] and (plastic[0].pre, plastic[0].post) == (128, 64)
    rule = plastic[0].rule
    assert rule.modulators == {"m_plus": "pre", "m_minus": "post"}
    assert rule.state["E_plus"].scope == rule.state["E_minus"].scope == "synapse"
    assert rule.params["gamma"].value == pytest.approx(math.exp(-1 / 200))
    lr = rule.params["lr"]
    assert lr.scope == "synapse" and lr.learnable and lr.init.dist == "uniform"
    assert (lr.init.args["low"], lr.init.args["high"], lr.init.scale) == (0.0, 1.0, 1e-3)
    assert str(rule.schedules["eta"]) == "(exp((1.0 / t)) - 1.0)"
    mods = {m.name: m for m in sma.nodes("modulator")}
    assert {n: (m.index, m.size) for n, m in mods.items()} == {"plastic.m_plus": ("pre", 128), "plastic.m_minus": ("post", 64)}
    routes = {(u, v): d["ir"] for u, v, d in sma.graph.edges(data=True) if d["ir"].kind == "route"}
    assert (routes[("mu", "plastic.m_plus")].lo, routes[("mu", "plastic.m_plus")].hi) == (0, 128)
    assert (routes[("mu", "plastic.m_minus")].lo, routes[("mu", "plastic.m_minus")].hi) == (128, 192)
    assert sma.graph.graph["outputs"] == {"action": {"node": "joints", "size": 12}, "value": {"node": "critic", "size": 1}}


def test_sma_schedule_runs_plasticity_after_its_post_population(sma) -> None:
    ops = [s.get("name") or s.get("projection") for s in sma.schedule]
    assert ops.index("h1") < ops.index("h2") < ops.index("h3") < ops.index("joints")
    assert ops.index("plastic") > ops.index("h3") and ops.index("plastic") > ops.index("mu")
    h3 = next(s for s in sma.schedule if s.get("name") == "h3")
    assert h3["projections"] == ["plastic"]


def test_sma_cost_by_hand(sma) -> None:
    c = sma.cost
    synapses = 48 * 512 + 512 * 128 + 128 * 64 + 64 * 12
    mu = 4 * 256 + 256 * 128 + 128 * 192
    critic = 52 * 512 + 512 * 256 + 256 * 128 + 128 * 1
    assert c["synapses"] == synapses and c["plastic_synapses"] == 128 * 64
    assert c["macs_per_step"] == synapses + mu + critic
    neurons_state = (512 + 128 + 64 + 12) * 2  # v and the output of every neuron
    plastic_state = 128 * 64 * 3 + 128 + 64  # W, E+, E- per synapse; x_pre, x_post
    elems = neurons_state + plastic_state + (192 + 1) + (128 + 64) + 1  # module outputs, modulators, t
    assert c["state_bytes_per_sample"] == elems * 4
    lr = 128 * 64  # per-synapse learnable rates
    modules = sum(a * b + b for a, b in [(4, 256), (256, 128), (128, 192), (52, 512), (512, 256), (256, 128), (128, 1)])
    assert c["learnable_parameters"] == synapses + lr + modules


def test_recurrent_delay_is_scheduled_and_costed() -> None:
    ir = build_ir(str(EXAMPLES / "reward_stdp.yaml"))
    assert ir.schedule[-1] == {"op": "store_delayed", "projections": ["recurrent"]}
    rec = next(e for e in ir.projections() if e.name == "recurrent")
    assert rec.delay == 1 and rec.source == rec.target == "h"
    assert next(m for m in ir.nodes("modulator")).index == "projection"


def test_conv_history_shapes() -> None:
    ir = build_ir(str(SPECS / "sma_estimator.yaml"))
    phi = ir.node("phi")
    # RMA's adaptation module over 50 steps: (50-8)/4+1 = 11, 11-5+1 = 7, 7-5+1 = 3
    assert [c["length_out"] for c in phi.convs] == [11, 7, 3]
    assert phi.layers == [(60, 32), (96, 192)]


def test_json_round_trip(sma, tmp_path: Path) -> None:
    data = to_json_dict(sma)
    text = json.dumps(data)
    g = nx.node_link_graph(json.loads(text), edges="edges", multigraph=True, directed=True)
    assert set(g.nodes) == set(sma.graph.nodes)
    assert g.number_of_edges() == sma.graph.number_of_edges()
    assert g.nodes["h1"]["model"] == "lif" and g.graph["rules"]["dual_eligibility"]["writes_weight"]
    assert g.graph["neurons"]["lif"]["update"] == ["v = alpha * v + I"]


def test_dot_and_files(sma, tmp_path: Path) -> None:
    dot = to_dot(sma)
    assert dot.startswith('digraph "sma"') and '"h2" -> "h3"' in dot and "penwidth=2.5" in dot
    written, summary, _ = write_outputs(sma, tmp_path / "out")
    drawn = shutil.which("dot") is not None  # without Graphviz the picture is left out (test_png_without_graphviz)
    assert {p.name for p in written} == {"ir.json", "graph.dot", "summary.txt"} | ({"graph.png"} if drawn else set())
    if drawn:
        assert (tmp_path / "out" / "graph.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "plastic synapses         8,192" in summary


def test_png_without_graphviz(sma, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import shutil

    monkeypatch.setattr(shutil, "which", lambda _name: None)
    written, _, notes = write_outputs(sma, tmp_path / "auto")  # by default: no picture, and a note saying so
    assert "graph.png" not in {p.name for p in written} and not (tmp_path / "auto" / "graph.png").exists()
    assert notes and "graphviz 'dot' not found" in notes[0] and "--png" in notes[0]
    _, _, notes = write_outputs(sma, tmp_path / "mpl", png=True)  # asked for: drawn with matplotlib
    assert (tmp_path / "mpl" / "graph.png").read_bytes()[:4] == b"\x89PNG"
    assert notes and "matplotlib" in notes[0]


def test_experiment_specs_match_the_simulator() -> None:
    """The network specs name the observation fields and the privileged size the environment produces."""
    from snnspec.sim.observations import OBS_FIELDS
    from snnspec.sim.randomization import PRIVILEGED_DIM

    for name in ("sma.yaml", "sma_nonplastic.yaml", "sma_plastic.yaml", "sma_estimator.yaml"):
        ir = build_ir(str(SPECS / name))
        obs = ir.node("obs")
        assert [(f[0], f[1]) for f in obs.fields] == [(n, s) for n, s, _ in OBS_FIELDS], name
        for n, s, scale in OBS_FIELDS:
            if isinstance(scale, float):
                assert dict((f[0], f[2]) for f in obs.fields)[n] == scale, (name, n)
        assert ir.node("privileged").size == PRIVILEGED_DIM
    hist = build_ir(str(SPECS / "sma_estimator.yaml")).node("history")
    assert hist.size == 48 + 12
    assert build_ir(str(SPECS / "rma.yaml")).node("privileged").size == PRIVILEGED_DIM
