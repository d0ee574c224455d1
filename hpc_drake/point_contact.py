"""The empty discrete plant every model here starts from: the arm's workcell
(robot.workcell), the humanoid and the half-cheetah (humanoid.model, cheetah.model).

Point contact (no hydroelastic geometry is needed for rigid boxes, links and feet) under a
SAP-family discrete approximation; never TAMSI.
"""

from __future__ import annotations

from pydrake.geometry import SceneGraph
from pydrake.multibody.plant import (AddMultibodyPlantSceneGraph, ContactModel, DiscreteContactApproximation,
                                     MultibodyPlant)

CONTACT_APPROXIMATIONS = {
    "lagged": DiscreteContactApproximation.kLagged,
    "sap": DiscreteContactApproximation.kSap,
    "similar": DiscreteContactApproximation.kSimilar,
}
DEFAULT_CONTACT_APPROXIMATION = "lagged"


def add_point_contact_plant(builder, time_step: float,
                            contact_approximation: str = DEFAULT_CONTACT_APPROXIMATION
                            ) -> tuple[MultibodyPlant, SceneGraph]:
    """A MultibodyPlant ("plant") + SceneGraph ("scene_graph") in `builder`, discrete at
    `time_step` s, point contact under `contact_approximation` (a key of CONTACT_APPROXIMATIONS);
    ValueError naming the argument otherwise."""
    if contact_approximation not in CONTACT_APPROXIMATIONS:
        raise ValueError(f"contact_approximation must be one of {sorted(CONTACT_APPROXIMATIONS)}, "
                         f"got {contact_approximation!r}")
    if not time_step > 0:
        raise ValueError(f"time_step must be > 0 (a discrete plant), got {time_step!r}")
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    plant.set_name("plant")
    scene_graph.set_name("scene_graph")
    plant.set_discrete_contact_approximation(CONTACT_APPROXIMATIONS[contact_approximation])
    plant.set_contact_model(ContactModel.kPoint)
    return plant, scene_graph
