"""Write the IR out: node-link JSON, Graphviz DOT, a PNG drawing and the summary table."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

import networkx as nx

from snnspec.ir.build import IR

_STYLE = {
    "input": 'shape=box, style="filled", fillcolor="#e8e8e8"',
    "population": 'shape=ellipse, style="filled", fillcolor="#ffd966"',
    "readout": 'shape=ellipse, style="filled", fillcolor="#9fc5e8"',
    "module": 'shape=box, style="rounded,filled", fillcolor="#b6d7a8"',
    "modulator": 'shape=diamond, style="filled", fillcolor="#f4cccc"',
}


def to_json_dict(ir: IR) -> dict[str, Any]:
    """The IR as node-link data, with the checked neuron models and rules it uses."""
    g = nx.MultiDiGraph()
    g.graph.update({k: v for k, v in ir.graph.graph.items()})
    for n, d in ir.graph.nodes(data=True):
        g.add_node(n, **d["ir"].to_dict())
    for u, v, k, d in ir.graph.edges(keys=True, data=True):
        g.add_edge(u, v, key=k, **d["ir"].to_dict())
    used_models = sorted({p.model.name for p in ir.nodes("population")})
    used_rules = sorted({e.rule.name for e in ir.projections() if e.rule is not None})
    g.graph["neurons"] = {m: ir.checked.neurons[m].to_dict() for m in used_models}
    g.graph["rules"] = {r: ir.checked.rules[r].to_dict() for r in used_rules}
    g.graph["constants"] = dict(ir.checked.constants)  # inlined into the equations above; dt included
    g.graph["files"] = list(ir.spec.files)
    data = nx.node_link_data(g, edges="edges")
    data["snnspec_ir"] = 1
    return data


def _q(s: str) -> str:
    """A DOT string; labels use DOT's own \\n escape, so only quotes need escaping."""
    return '"' + s.replace('"', '\\"') + '"'


def to_dot(ir: IR) -> str:
    """The graph in Graphviz DOT: shapes by node kind, plastic projections bold red, delays dashed."""
    lines = [f"digraph {_q(ir.name)} {{", "  rankdir=LR;", '  node [fontname="Helvetica", fontsize=11];',
             '  edge [fontname="Helvetica", fontsize=9];']
    for n, d in ir.graph.nodes(data=True):
        node = d["ir"]
        kind = node.kind
        if kind == "population":
            label = f"{n}\\n{node.model.name} × {node.size}"
            kind = "readout" if node.role == "readout" else kind
        elif kind == "input":
            label = f"{n}\\n{node.size}" + (f" × {node.history} steps" if node.history > 1 else "")
        elif kind == "module":
            label = f"{n}\\n{node.module} {node.in_size}→{node.size}" if node.in_size else f"{n}\\n{node.module} {node.size}"
        else:
            label = f"{node.modulator}\\n({node.index}, {node.size})"
        lines.append(f"  {_q(n)} [label={_q(label)}, {_STYLE[kind]}];")
    for u, v, d in ir.graph.edges(data=True):
        e = d["ir"]
        if e.kind == "projection":
            label = f"{e.name}\\n{e.pre}×{e.post}" + (f"\\n{e.rule.name}" if e.rule else "")
            if e.rows is not None:
                label += f"\\n{len(e.rows)} of {e.pre} rows"  # field connectivity
            elif e.masked:
                label += f"\\np = {e.density:g}"
            attrs = [f"label={_q(label)}"]
            if e.rule is not None:
                attrs += ['color="#cc0000"', "penwidth=2.5", 'fontcolor="#cc0000"']
            if e.delay:
                attrs += ["style=dashed", "constraint=false"]
        elif e.kind == "route":
            attrs = [f"label={_q(f'[{e.lo}:{e.hi}]')}", "style=dotted", 'color="#cc4125"']
        else:
            attrs = ['color="#999999"', "arrowsize=0.6"]
        lines.append(f"  {_q(u)} -> {_q(v)} [{', '.join(attrs)}];")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _png_matplotlib(ir: IR, path: Path) -> None:
    os.environ.setdefault("MPLBACKEND", "Agg")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g = nx.DiGraph()
    for n in ir.graph.nodes:
        g.add_node(n)
    for u, v, d in ir.graph.edges(data=True):
        if getattr(d["ir"], "delay", 0) == 0 and u != v:
            g.add_edge(u, v)
    for layer, nodes in enumerate(nx.topological_generations(g) if nx.is_directed_acyclic_graph(g) else [list(g.nodes)]):
        for n in nodes:
            g.nodes[n]["layer"] = layer
    pos = nx.multipartite_layout(g, subset_key="layer")
    colors = {"input": "#e8e8e8", "population": "#ffd966", "module": "#b6d7a8", "modulator": "#f4cccc"}
    fig, ax = plt.subplots(figsize=(11, 5))
    node_colors = [colors[ir.graph.nodes[n]["ir"].kind] for n in g.nodes]
    nx.draw_networkx_nodes(g, pos, ax=ax, node_color=node_colors, node_size=1800, edgecolors="#555555")
    nx.draw_networkx_labels(g, pos, ax=ax, font_size=8)
    plastic = [(e.source, e.target) for e in ir.projections() if e.rule is not None and e.delay == 0]
    nx.draw_networkx_edges(g, pos, ax=ax, edgelist=[e for e in g.edges if e not in plastic], node_size=1800, arrows=True)
    nx.draw_networkx_edges(g, pos, ax=ax, edgelist=plastic, edge_color="#cc0000", width=2.5, node_size=1800, arrows=True)
    ax.set_title(ir.name)
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_png(ir: IR, dot_text: str, path: Path) -> str | None:
    """Draw with Graphviz when installed, else with matplotlib; returns a note on the fallback."""
    exe = shutil.which("dot")
    if exe:
        try:
            subprocess.run([exe, "-Tpng", "-o", str(path)], input=dot_text.encode(), check=True, capture_output=True, timeout=30)
            return None
        except (subprocess.SubprocessError, OSError) as exc:
            note = f"graphviz failed ({exc}); drew graph.png with matplotlib"
    else:
        note = "graphviz 'dot' not found; drew graph.png with matplotlib (install graphviz for a better layout)"
    _png_matplotlib(ir, path)
    return note


def summary_table(ir: IR) -> str:
    """The summary printed by ``snnspec compile`` and written to summary.txt."""
    c = ir.cost
    rows = [
        ("populations", f"{c['populations']}"),
        ("neurons", f"{c['neurons']:,}"),
        ("synapses", f"{c['synapses']:,}"),
        ("plastic synapses", f"{c['plastic_synapses']:,}"),
        ("learnable parameters", f"{c['learnable_parameters']:,}"),
        ("state bytes per sample", f"{c['state_bytes_per_sample']:,} ({c['state_bytes_per_sample'] / 1024:.1f} KiB)"),
        ("MACs per step", f"{c['macs_per_step']:,}"),
        ("plasticity ops per step", f"{c['plasticity_ops_per_step']:,}"),
    ]
    width = max(len(k) for k, _ in rows)
    out = [f"network '{ir.name}'"]
    out += [f"  {k:<{width}}  {v}" for k, v in rows]
    out.append("  schedule: " + " -> ".join(
        s.get("name") or (f"plasticity({s['projection']})" if "projection" in s else "store_delayed") for s in ir.schedule))
    pops = ir.nodes("population")
    if pops:
        out.append("")
        w = max(len(p.name) for p in pops)
        out.append(f"  {'population':<{max(w, 10)}}  {'model':<10} {'size':>6}  role")
        for p in pops:
            out.append(f"  {p.name:<{max(w, 10)}}  {p.model.name:<10} {p.size:>6}  {p.role}")
    return "\n".join(out)


def write_text(path: Path, text: str) -> None:
    """Write a file atomically (a reader never sees half of it)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_outputs(ir: IR, folder: Path, png: bool | None = None) -> tuple[list[Path], str, list[str]]:
    """Write ir.json, graph.dot, summary.txt (and graph.png) into ``folder``. ``png``: True draws it (with
    matplotlib when Graphviz is missing), False never, None (the default) only when Graphviz is installed —
    the matplotlib fallback costs more than the rest of a compile."""
    from snnspec.errors import Diagnostic, SpecError

    if folder.exists() and not folder.is_dir():
        raise SpecError([Diagnostic(str(folder), 0, 0, "", "output path exists and is not a folder")])
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SpecError([Diagnostic(str(folder), 0, 0, "", f"cannot create output folder: {exc.strerror or exc}")]) from None
    notes: list[str] = []
    written = []
    dot_text = to_dot(ir)
    summary = summary_table(ir)
    for name, text in (("ir.json", json.dumps(to_json_dict(ir), indent=1) + "\n"), ("graph.dot", dot_text), ("summary.txt", summary + "\n")):
        write_text(folder / name, text)
        written.append(folder / name)
    if png is None and shutil.which("dot") is None:
        notes.append("graph.png not drawn: graphviz 'dot' not found (install graphviz, or pass --png to draw it with matplotlib)")
        png = False
    if png is None or png:
        note = write_png(ir, dot_text, folder / "graph.png")
        if note:
            notes.append(note)
        written.append(folder / "graph.png")
    return written, summary, notes
