"""The soft wrist model: parameters, kinematics, tendons and Lagrangian dynamics.

Pure mathematics (numpy and scipy only). See ``docs/model.md`` for the derivation; the paper's
printed terms are available as the "paper-printed" variant for comparison only.
"""

from __future__ import annotations

from softwrist.model.dynamics import (
    DynamicsTerms,
    actuation_matrix,
    damping_coefficient,
    dynamics_terms,
    energies,
    forward_dynamics,
    tip_jacobian,
)
from softwrist.model.kinematics import (
    arc_from_curvature,
    arc_from_tip_pose,
    arc_from_tip_position,
    backbone_points_from_arc,
    curvature_from_arc,
    rotation_from_arc,
    tip_pose_from_arc,
    tip_pose_from_curvature,
    wrap_angle,
)
from softwrist.model.params import PayloadParams, TendonParams, WristParams
from softwrist.model.planar import KTerms, PlanarTerms, k_terms, moment_arm, planar_terms
from softwrist.model.polar import coriolis_matrix_arc, mass_matrix_arc
from softwrist.model.tendons import (
    generalized_force_from_tensions,
    tendon_jacobian_arc,
    tendon_jacobian_curvature,
    tendon_lengths_from_arc,
    tendon_lengths_from_curvature,
)

__all__ = [
    "DynamicsTerms",
    "KTerms",
    "PayloadParams",
    "PlanarTerms",
    "TendonParams",
    "WristParams",
    "actuation_matrix",
    "arc_from_curvature",
    "arc_from_tip_pose",
    "arc_from_tip_position",
    "backbone_points_from_arc",
    "coriolis_matrix_arc",
    "curvature_from_arc",
    "damping_coefficient",
    "dynamics_terms",
    "energies",
    "forward_dynamics",
    "generalized_force_from_tensions",
    "k_terms",
    "mass_matrix_arc",
    "moment_arm",
    "planar_terms",
    "rotation_from_arc",
    "tendon_jacobian_arc",
    "tendon_jacobian_curvature",
    "tendon_lengths_from_arc",
    "tendon_lengths_from_curvature",
    "tip_jacobian",
    "tip_pose_from_arc",
    "tip_pose_from_curvature",
    "wrap_angle",
]
