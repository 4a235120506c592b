"""Simulated recording sessions: extrinsics (V target at still poses, carried between them), intrinsics
(circle-grid board at many poses), fusion (persons, radiator).

Every session is deterministic for its ``seed``: the scene (poses, paths) comes from
``default_rng([seed, 1])``, the sensor noise from ``default_rng([seed, 2])``.

One module per session kind, all re-exported here (``from lasertherm.sim.sessions import ...`` keeps
working): :mod:`.session_extrinsics`, :mod:`.session_intrinsics`, :mod:`.session_fusion`; what they share
(:class:`Session`, :data:`TOPICS`, :func:`rig_truth`, the renderers and the sensor stream) is in
:mod:`.session_common`.
"""

from __future__ import annotations

from lasertherm.sim.session_common import TOPICS, Session, rig_truth
from lasertherm.sim.session_extrinsics import (
    PoseTimeline,
    check_target_pose,
    plane_cut,
    sample_target_poses,
    simulate_extrinsics,
    target_pose,
)
from lasertherm.sim.session_fusion import (
    FUSION_SCENARIOS,
    PersonPath,
    person_truth,
    simulate_fusion,
)
from lasertherm.sim.session_intrinsics import (
    BOARD_POSE_KEYS,
    sample_board_poses,
    simulate_intrinsics,
    truth_T_optical_board,
)

__all__ = [
    "BOARD_POSE_KEYS",
    "FUSION_SCENARIOS",
    "TOPICS",
    "PersonPath",
    "PoseTimeline",
    "Session",
    "check_target_pose",
    "person_truth",
    "plane_cut",
    "rig_truth",
    "sample_board_poses",
    "sample_target_poses",
    "simulate_extrinsics",
    "simulate_fusion",
    "simulate_intrinsics",
    "target_pose",
    "truth_T_optical_board",
]
