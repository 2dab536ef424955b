"""The paper's formation control as a pure library: numpy (and scipy's assignment), no I/O.

    from carbot.formation import Formation, Params, view, assign, plan_step, converged
"""

from carbot.formation.assign import Assignment, assign
from carbot.formation.control import Motion, Plan, plan_step, radial_speed
from carbot.formation.converge import converged, placed, shape_error
from carbot.formation.params import Params
from carbot.formation.shape import Formation, FormationError, Targets
from carbot.formation.view import CollisionError, collision_weights, cost, cost_matrix, kappa, view

__all__ = [
    "Assignment", "CollisionError", "Formation", "FormationError", "Motion", "Params", "Plan", "Targets",
    "assign", "collision_weights", "converged", "cost", "cost_matrix", "kappa", "plan_step",
    "placed", "radial_speed", "shape_error", "view",
]
