"""Step 1 of the target method: the initial ``T_camera_laser`` and each pose's hypothesis.

Per pose, closed form: for every image pose hypothesis (``T_camera_target`` from the outline) and every
wing → triangle assignment, the scan's apex and end points are placed on the hinge and the outer edges
(:func:`lasertherm.calibration.laser_features.place_on_edges`), Kabsch gives ``T_target_laser``, so
``T_camera_laser = T_camera_target T_target_laser``. :func:`initial_estimates` takes the candidate agreed on
by most poses (and a rival cluster if almost as many agree); :func:`choose_hypotheses` keeps per pose the
hypothesis that fits best with that ``T_camera_laser`` held fixed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from lasertherm.calibration.extrinsics.data import ExtrinsicsConfig, PoseData
from lasertherm.calibration.extrinsics.model import (
    _kabsch,
    _make_pose,
    _perturb,
    _Pose,
    _Problem,
    keep_plate_points,
)
from lasertherm.calibration.laser_features import hinge_segment, place_on_edges
from lasertherm.calibration.target import Target
from lasertherm.calibration.thermal_target import OutlineModel, PoseCandidate
from lasertherm.errors import CalibrationError
from lasertherm.geometry.camera import CameraModel
from lasertherm.geometry.transforms import RigidTransform

Array = npt.NDArray[np.float64]


def _candidates_of_pose(
    pd: PoseData, target: Target, outline: OutlineModel
) -> list[tuple[RigidTransform, PoseCandidate, tuple[int, int]]]:
    """Candidate ``T_camera_laser`` from one pose (closed form; see the module doc)."""
    hinge = hinge_segment(target)
    A_l = pd.v.apex_laser
    E_l = [pd.v.wings[0].end_laser, pd.v.wings[1].end_laser]
    out = []
    for assign in ((0, 1), (1, 0)):
        sols = []
        for e0 in target.outer_edges(assign[0]):
            for e1 in target.outer_edges(assign[1]):
                sols.extend(place_on_edges(A_l, E_l, hinge, [e0, e1]))
        for A_t, E0_t, E1_t in sols:
            src = np.stack([A_l, E_l[0], E_l[1]])
            dst = np.stack([A_t, E0_t, E1_t])
            T_target_laser = _kabsch(src, dst)
            for cand in pd.candidates:
                out.append((cand.T_camera_target @ T_target_laser, cand, assign))
    return out


def _mean_transform(Ts: list[RigidTransform]) -> RigidTransform:
    R = Rotation.from_matrix(np.stack([T.R for T in Ts])).mean().as_matrix()
    return RigidTransform(R, np.mean([T.t for T in Ts], axis=0))


def initial_estimates(
    poses: Sequence[PoseData], target: Target, outline: OutlineModel, config: ExtrinsicsConfig
) -> list[tuple[RigidTransform, int]]:
    """Consensus closed-form estimates of ``T_camera_laser``: the per-pose candidate agreed on by most poses
    (within ``consensus_rot_deg`` / ``consensus_trans``), averaged with the nearest candidate of each
    agreeing pose; and, if another candidate outside that cluster is agreed on by almost as many poses
    (``rival_fraction``), that rival too. Returns ``[(T, n_agreeing_poses), ...]``, best first."""
    per_pose = [_candidates_of_pose(pd, target, outline) for pd in poses]
    flat = [(k, c[0]) for k, cs in enumerate(per_pose) for c in cs]
    if not flat:
        raise CalibrationError(
            "the scan's V and the thermal outline fit together in no pose; check that the target file "
            "matches the target used"
        )
    rot_tol = np.deg2rad(config.consensus_rot_deg)
    Rs = np.stack([T.R for _, T in flat])
    ts = np.stack([T.t for _, T in flat])
    owner = np.array([k for k, _ in flat])
    cos_tol = np.cos(rot_tol)
    scores: list[tuple[int, float]] = []
    closes = []
    for i in range(len(flat)):
        cosang = (np.einsum("ijk,jk->i", Rs, Rs[i]) - 1.0) / 2.0
        dist = np.linalg.norm(ts - ts[i], axis=1)
        close = (cosang >= cos_tol) & (dist <= config.consensus_trans)
        closes.append(close)
        scores.append((len(set(owner[close].tolist())), -float(np.sum(dist[close]))))

    def estimate(i: int) -> RigidTransform:
        cosang = (np.einsum("ijk,jk->i", Rs, Rs[i]) - 1.0) / 2.0
        dist = np.linalg.norm(ts - ts[i], axis=1)
        cost = (1.0 - cosang) / (1.0 - cos_tol) + dist / config.consensus_trans
        members = []
        for k in range(len(poses)):
            idx = np.flatnonzero((owner == k) & closes[i])
            if idx.size:
                members.append(flat[int(idx[np.argmin(cost[idx])])][1])
        return _mean_transform(members)

    order = sorted(range(len(flat)), key=lambda i: scores[i], reverse=True)
    best = order[0]
    out = [(estimate(best), scores[best][0])]
    for i in order[1:]:
        if scores[i][0] < max(config.min_poses, config.rival_fraction * scores[best][0]):
            break
        if not closes[best][i]:
            out.append((estimate(i), scores[i][0]))
            break
    return out


def initial_estimate(
    poses: Sequence[PoseData], target: Target, outline: OutlineModel, config: ExtrinsicsConfig
) -> RigidTransform:
    """The best of :func:`initial_estimates`."""
    return initial_estimates(poses, target, outline, config)[0][0]


def choose_hypotheses(
    poses: Sequence[PoseData],
    T_camera_laser: RigidTransform,
    camera: CameraModel,
    target: Target,
    outline: OutlineModel,
    config: ExtrinsicsConfig,
) -> list[tuple[_Pose, float]]:
    """Per pose: the image hypothesis and wing assignment that fit best with ``T_camera_laser`` held fixed
    (the pose's ``T_camera_target`` refined by a small robust least squares), and its normalised RMS
    residual."""
    out: list[tuple[_Pose, float]] = []
    for pd in poses:
        best: tuple[_Pose, float] | None = None
        top = pd.candidates[0].rms_px
        for cand in pd.candidates[: config.max_hypotheses]:
            if cand.rms_px > 3.0 * top + 1.0:
                continue
            trials = []
            for assign in ((0, 1), (1, 0)):
                P = _make_pose(pd, cand, assign, config)
                prob = _Problem([P], target, outline, camera)
                r0 = prob.residuals(np.zeros(12), T_camera_laser, [P.T_camera_target_init])
                trials.append((float(np.sqrt(np.mean(r0 * r0))), P, prob))
            # the wing -> triangle assignment that fits far worse before refinement is not refined
            low = min(t[0] for t in trials)
            for rms0, P, prob in trials:
                if rms0 > config.assign_ratio * low:
                    continue

                def fun(xp: Array, prob: _Problem = prob, P: _Pose = P) -> Array:
                    return prob.residuals(
                        np.concatenate([np.zeros(6), xp]), T_camera_laser, [P.T_camera_target_init]
                    )

                sol = least_squares(
                    fun, np.zeros(6), method="trf", loss=config.loss, f_scale=config.f_scale, max_nfev=8
                )
                P.T_camera_target_init = _perturb(P.T_camera_target_init, sol.x)
                r = fun(np.zeros(6))
                rms = float(np.sqrt(np.mean(r * r)))
                if best is None or rms < best[1]:
                    best = (P, rms)
        if best is not None:
            keep_plate_points(best[0], T_camera_laser, best[0].T_camera_target_init, target, config)
            out.append(best)
    return out
