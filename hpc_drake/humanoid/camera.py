"""The locomotion envs' render_mode='rgb_array': a side camera that follows the model (VTK,
offscreen, no display needed), over a floor marked every metre so that the motion shows.

Gymnasium's MuJoCo locomotion envs render 480 x 480 from a camera that tracks the body; this
one does the same from the model's left (looking along +y, forward to the right of the image):
the camera's target is a point the env gives each frame (the humanoid's centre of mass, the
walker's and the half-cheetah's root), at a height and distance of the model's
(`TrackingCamera`). The floor's marks are anchored visual geometry of the render only (no
collision role, added only to an env made with render_mode='rgb_array'): the physics of a
rendering env is the physics of any other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.geometry import (Box, ClippingRange, ColorRenderCamera, GeometryInstance, IllustrationProperties,
                              LightParameter, MakeRenderEngineVtk, PerceptionProperties, RenderCameraCore,
                              RenderEngineVtkParams, Rgba)
from pydrake.math import RigidTransform
from pydrake.systems.sensors import CameraInfo

from hpc_drake.envs.camera import look_at

RENDERER = "hpc_drake_locomotion_vtk"
WIDTH = HEIGHT = 480  # Gymnasium's MuJoCo envs' default image
FOV_Y = np.pi / 4
# the floor's marks: a 4 cm line across the walkway every metre, from behind the start to past
# where a 15 s episode at the run's 3 m/s ceiling ends
MARK_SPACING = 1.0  # m
MARK_RANGE = (-5, 60)  # m, x of the first and last mark
MARK_SIZE = (0.04, 60.0, 0.002)  # m: along x, across (y, to the horizon), thickness (its top 2 mm above the floor)
MARK_COLOR = Rgba(0.85, 0.85, 0.85, 1.0)
# VTK's default light is a headlight, which leaves the floor, seen at a grazing angle, almost
# black: a light from above (and ahead, so the bodies' fronts are lit) plus a dimmer headlight
LIGHTS = (LightParameter(type="directional", frame="world", direction=[0.3, 0.6, -1.0], intensity=1.0),
          LightParameter(type="directional", frame="camera", direction=[0.0, 0.0, 1.0], intensity=0.5))


@dataclass(frozen=True)
class TrackingCamera:
    """Where the camera sits relative to the point it follows: `distance` to its left (-y),
    at `eye_height` above the floor, looking at the point's x and y at `target_height`."""

    distance: float
    eye_height: float
    target_height: float

    def pose(self, point) -> RigidTransform:
        x, y = float(point[0]), float(point[1])
        return look_at((x, y - self.distance, self.eye_height), (x, y, self.target_height))


def add_renderer(scene_graph) -> None:
    """The VTK render engine and the floor's marks, in a SceneGraph not yet in a context."""
    scene_graph.AddRenderer(RENDERER, MakeRenderEngineVtk(RenderEngineVtkParams(lights=list(LIGHTS))))
    source = scene_graph.RegisterSource("floor_marks")
    perception = PerceptionProperties()
    perception.AddProperty("phong", "diffuse", MARK_COLOR)
    illustration = IllustrationProperties()
    illustration.AddProperty("phong", "diffuse", MARK_COLOR)
    for k, x in enumerate(np.arange(MARK_RANGE[0], MARK_RANGE[1] + 0.5 * MARK_SPACING, MARK_SPACING)):
        pose = RigidTransform([x, 0.0, MARK_SIZE[2] / 2])
        geometry = scene_graph.RegisterAnchoredGeometry(source, GeometryInstance(pose, Box(*MARK_SIZE), f"mark_{k}"))
        scene_graph.AssignRole(source, geometry, perception)
        scene_graph.AssignRole(source, geometry, illustration)


def color_camera() -> ColorRenderCamera:
    core = RenderCameraCore(RENDERER, CameraInfo(WIDTH, HEIGHT, FOV_Y), ClippingRange(0.05, 100.0), RigidTransform())
    return ColorRenderCamera(core, False)


def render(scene_graph, root_context, camera: ColorRenderCamera, pose: RigidTransform) -> np.ndarray:
    """The (HEIGHT, WIDTH, 3) uint8 image of the scene in `root_context` from `pose` (in world)."""
    query = scene_graph.get_query_output_port().Eval(scene_graph.GetMyContextFromRoot(root_context))
    image = query.RenderColorImage(camera, scene_graph.world_frame_id(), pose)
    return np.array(image.data[:, :, :3], copy=True)
