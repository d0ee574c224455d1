"""An offscreen RGB camera over the workcell (VTK, no display needed) for render_mode='rgb_array'."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import (ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera,
                              MakeRenderEngineVtk, RenderCameraCore, RenderEngineVtkParams)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.systems.sensors import CameraInfo, RgbdSensor

RENDERER = "hpc_drake_vtk"
WIDTH, HEIGHT, FOV_Y = 320, 240, np.pi / 4
# Looking at the table from the front-right, above: the arm, the box region and the destination
CAMERA_POSE = RigidTransform(RollPitchYaw(-2.2, 0.0, 2.4), [1.35, -0.9, 0.85])


def add_camera(builder, scene_graph, pose: RigidTransform = CAMERA_POSE):
    """Adds a VTK render engine (once) and an RgbdSensor named "camera"; returns the sensor."""
    if not scene_graph.HasRenderer(RENDERER):
        scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams()))
    core = RenderCameraCore(RENDERER, CameraInfo(WIDTH, HEIGHT, FOV_Y), ClippingRange(0.05, 10.0),
                            RigidTransform())
    color = ColorRenderCamera(core, False)
    depth = DepthRenderCamera(core, DepthRange(0.05, 10.0))
    world_id = scene_graph.world_frame_id()
    sensor = builder.AddNamedSystem("camera", RgbdSensor(world_id, pose, color, depth))
    builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
    return sensor
