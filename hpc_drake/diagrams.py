"""`hpc-drake diagram`: render system diagrams to SVG and PNG (pydot + Graphviz `dot`).

A small registry maps a name to a function that builds a Diagram; others add theirs with

    from hpc_drake.diagrams import register
    @register("picking_controller", max_depth=2)
    def _build(): return build_compound_controller("picking", primitives="scripted")

max_depth: how many levels of nested Diagrams are drawn open (None: all).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Callable

DIAGRAMS: dict[str, Callable[[], object]] = {}
MAX_DEPTHS: dict[str, int | None] = {}  # name -> max_depth for render


def register(name: str, max_depth: int | None = None):
    """Decorator: add a zero-argument Diagram builder under `name`, rendered to `max_depth`."""
    def wrap(build: Callable[[], object]):
        if name in DIAGRAMS:
            raise ValueError(f"diagram {name!r} is already registered")
        DIAGRAMS[name] = build
        MAX_DEPTHS[name] = max_depth
        return build
    return wrap


@register("station")
def _station():
    """The workcell with its controllers: plant, OSC, ee pose, action-to-target, gripper."""
    from hpc_drake.control.station import build_station

    diagram, _ = build_station()
    return diagram


@register("workcell")
def _workcell():
    """The plant and scene graph alone (table, box, destination marker, Jaco2)."""
    from pydrake.systems.framework import DiagramBuilder

    from hpc_drake.robot.workcell import make_workcell

    builder = DiagramBuilder()
    make_workcell(builder)
    diagram = builder.Build()
    diagram.set_name("workcell")
    return diagram


def render(diagram, out_dir, name: str, max_depth: int | None = None) -> list[Path]:
    """Write <out_dir>/<name>.svg and .png for `diagram`; returns the paths."""
    import pydot

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    dot = diagram.GetGraphvizString() if max_depth is None else diagram.GetGraphvizString(max_depth=max_depth)
    graphs = pydot.graph_from_dot_data(stable_dot(dot))
    if not graphs:
        raise RuntimeError(f"pydot could not parse the Graphviz string of {name!r}")
    graph = graphs[0]
    paths = [out / f"{name}.svg", out / f"{name}.png"]
    try:
        graph.write_svg(str(paths[0]))
        graph.write_png(str(paths[1]))
    except FileNotFoundError as err:  # pydot raises this when `dot` is missing
        raise RuntimeError("Graphviz `dot` not found: install graphviz (apt-get install graphviz)") from err
    return paths


_SYSTEM_ID = re.compile(r"(digraph _|clusters?|\bs)(\d+)")


def stable_dot(dot: str) -> str:
    """The same Graphviz text for the same Diagram in any process, so regenerated files only
    change when the diagram does: Drake names nodes by global system ids (they depend on what
    was built before) and lists edges in a pointer-hashed order. Ids are renumbered by first
    appearance and each run of edge lines is sorted."""
    ids: dict[str, str] = {}
    dot = _SYSTEM_ID.sub(lambda m: m.group(1) + ids.setdefault(m.group(2), str(len(ids))), dot)
    lines, edges = [], []
    for line in dot.splitlines():
        if " -> " in line:
            edges.append(line)
            continue
        lines += sorted(edges) + [line]
        edges = []
    return "\n".join(lines + sorted(edges)) + "\n"


def add_arguments(parser) -> None:
    parser.add_argument("--out", default="diagrams", help="output directory (default: diagrams)")
    parser.add_argument("names", nargs="*", help="diagrams to render (default: all registered)")


def run(args) -> int:
    _load_plugins()
    names = args.names or sorted(DIAGRAMS)
    unknown = [n for n in names if n not in DIAGRAMS]
    if unknown:
        raise SystemExit(f"unknown diagram(s) {unknown}; known: {sorted(DIAGRAMS)}")
    for name in names:
        for path in render(DIAGRAMS[name](), args.out, name, max_depth=MAX_DEPTHS.get(name)):
            print(f"wrote {path}")
    return 0


def _load_plugins() -> None:
    """Import modules that register more diagrams, when they exist (systems, envs)."""
    import importlib

    for module in ("hpc_drake.systems.diagrams", "hpc_drake.envs.diagrams"):
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as err:
            if err.name != module:
                raise
