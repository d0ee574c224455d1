"""`hpc-drake demo`: for now, the scripted pick in the station, recorded for meshcat.

Writes under --out (default runs/demo): the rendered station diagram (SVG, PNG) and
pick.html, a self-contained meshcat recording that replays offline in a browser.
Later this becomes the trained-hierarchy demo.
"""

from __future__ import annotations

from pathlib import Path


def add_arguments(parser) -> None:
    parser.add_argument("--out", default="runs/demo", help="output directory (default: runs/demo)")
    parser.add_argument("--box-y", type=float, default=0.0, help="box spawn y (m, in [-0.1, 0.1])")


def run(args) -> int:
    import numpy as np
    from pydrake.geometry import StartMeshcat
    from pydrake.systems.analysis import Simulator

    from hpc_drake.control.station import build_station
    from hpc_drake.diagrams import render
    from hpc_drake.robot import scene
    from hpc_drake.robot.scripted_pick import run_scripted_pick

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    meshcat = StartMeshcat()
    diagram, station = build_station(meshcat=meshcat)
    for path in render(diagram, out, "station"):
        print(f"diagram: {path}")
    simulator = Simulator(diagram)
    diagram.GetInputPort("action").FixValue(simulator.get_mutable_context(), np.zeros(7))
    station.visualizer.StartRecording()
    result = run_scripted_pick(simulator, diagram, station, box_xy=(scene.BOX_DEFAULT_XY[0], args.box_y))
    station.visualizer.StopRecording()
    station.visualizer.PublishRecording()
    html = out / "pick.html"
    html.write_text(meshcat.StaticHtml())
    print(f"recording: {html} (open in a browser; works offline)")
    print(f"scripted pick: lifted={result.lifted}, box rose {100 * result.max_height:.1f} cm, "
          f"held {result.hold_duration:.1f} s, {result.times[-1]:.1f} s simulated")
    return 0 if result.lifted else 1
