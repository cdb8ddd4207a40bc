"""Procedural close-contact motions (hug, arm over shoulder, dance hold) for 2 people, plus up to two
bystanders standing or walking near by, or (`group=True`) a close group of 3 to 5: a second touching pair
next to the first and, for an odd count, someone standing right beside them.

Each person's pose is explicit SMPL joint rotations (arms hanging, knees soft, ...); where two people
touch, the touching arms are placed by a small inverse-kinematics fit (torch Adam over collar, shoulder
and elbow rotations) onto targets on the partner's body, derived from the partner's own torso size
(measured on their shaped rest mesh). Bodies are spaced so their torsos touch (hug) or nearly (dance
hold); the motion is a gentle sway (the pair turning together, spines and heads swaying). Every frame
is then measured for interpenetration and pushed apart where needed (`contact`).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from avatarpose_core.body.interpenetration import MeshProbe, pair_penetration, probe_penetration

from .contact import separate_people
from .motion_refine import posed_joints
from .motion_types import Motion, MotionError, PersonMotion
from .procedural_poses import (Torso, body_ellipsoids, global_orient, measure_torso, reaching_start, standing_pose,
                               sway, walking_pose, _rv)
from .retarget import RetargetConfig, model_tensor, motion_vertices, resolve_body_model, sample_betas

log = logging.getLogger(__name__)

PROCEDURAL_MOTIONS = ("hug", "arm_over_shoulder", "dance_hold")
ARM_JOINTS = (13, 14, 16, 17, 18, 19)


@dataclass(frozen=True)
class ProceduralConfig:
    """Knobs of the procedural motions."""

    sway_deg: float = 6.0  # the pair turning together, peak
    spine_sway_deg: float = 2.0
    ik_iterations: int = 150
    penetration_tolerance_m: float = 0.015
    bystander_radius_m: tuple[float, float] = (1.6, 2.4)
    walk_speed_mps: float = 0.9
    group_pair_distance_m: tuple[float, float] = (0.9, 1.05)   # between the two pairs' centres
    group_bystander_m: tuple[float, float] = (0.7, 0.85)       # the odd one out, from the first pair's centre


class _Scene:
    """People being posed: betas, rest joints, torso sizes, headings, pelvis positions, key poses."""

    def __init__(self, model, betas: np.ndarray):
        self.model = model
        b = model_tensor(model, betas)
        with torch.no_grad():
            self.rest_vertices = model.rest_vertices(b).double().cpu().numpy()
            self.rest_joints = model.rest_joints(b).double().cpu().numpy()
        weights = model.lbs_weights.cpu().numpy()
        self.torso = [measure_torso(v, j, weights) for v, j in zip(self.rest_vertices, self.rest_joints)]
        self.betas = betas
        self.parents = model.parents.cpu()

    def transl(self, person: int, pelvis_xy: np.ndarray) -> np.ndarray:
        """Translation putting the pelvis at world (x, y) and at its rest height (lifted later)."""
        j0 = self.rest_joints[person, 0]  # the body model adds it unrotated: pelvis = j0 + transl
        return np.array([pelvis_xy[0], pelvis_xy[1], j0[1]]) - j0

    def joints(self, poses: np.ndarray, transl: np.ndarray) -> np.ndarray:
        """World joints (P, 24, 3) for key poses (P, 24, 3) and translations (P, 3)."""
        with torch.no_grad():
            j = posed_joints(torch.as_tensor(self.rest_joints[:len(poses)], dtype=torch.float32), self.parents,
                             torch.as_tensor(poses[:, None], dtype=torch.float32),
                             torch.as_tensor(transl[:, None], dtype=torch.float32))
        return j[:, 0].double().numpy()


def closest_approach(scene: _Scene, key: np.ndarray, pelvis: np.ndarray, direction: np.ndarray,
                     touch_m: float = 0.004, steps: int = 9) -> float:
    """Distance (m) between the two pelvises, B moved along `direction` (unit xy, towards A), at
    which their meshes in the key poses just touch (interpenetration about `touch_m`), by bisection."""
    transl = np.stack([scene.transl(i, pelvis[i]) for i in range(2)])
    f = lambda x: model_tensor(scene.model, x)  # noqa: E731
    with torch.no_grad():
        out = scene.model(f(scene.betas[:2]), f(key[:, 0]), f(key[:, 1:].reshape(2, 69)), f(transl))
    verts = out.vertices.double().cpu().numpy()
    faces = scene.model.faces.cpu().numpy()
    probe_a, probe_b = MeshProbe(verts[0], faces), MeshProbe(verts[1], faces)
    start = float(np.linalg.norm(pelvis[0] - pelvis[1]))
    step = np.array([direction[0], direction[1], 0.0])
    lo_move, hi_move = -0.3, start  # how far B moves towards A: negative is away
    for _ in range(steps):
        mid = 0.5 * (lo_move + hi_move)
        if probe_penetration(probe_a, probe_b, mid * step) > touch_m:
            hi_move = mid
        else:
            lo_move = mid
    return start - lo_move


def solve_arms(scene: _Scene, poses: np.ndarray, transl: np.ndarray, targets: dict, iterations: int,
               avoid: dict | None = None, arm_radius: float = 0.05) -> np.ndarray:
    """Fit arm rotations so chosen joints reach world targets: targets {(person, joint): (3,)}.

    Only collar, shoulder and elbow rotations of the people named in `targets` move; a prior keeps them
    near the starting pose, and points along each moving arm (hand and fingertips included) are kept
    outside the partner's torso and head ellipsoids `avoid` {person: (centres, axes, radii)}, grown by
    `arm_radius`. Returns the new poses (P, 24, 3).
    """
    f32 = dict(dtype=torch.float32)
    rest = torch.as_tensor(scene.rest_joints[:len(poses)], **f32)
    pose0 = torch.as_tensor(poses, **f32)[:, None]
    delta = torch.zeros_like(pose0, requires_grad=True)
    free = torch.zeros(pose0.shape[0], 1, 24, 1)
    for person, _ in targets:
        free[person, 0, list(ARM_JOINTS) + [20, 21]] = 1.0
    keys = list(targets)
    who = torch.tensor([k[0] for k in keys])
    which = torch.tensor([k[1] for k in keys])
    goal = torch.as_tensor(np.stack([targets[k] for k in keys]), **f32)
    tr = torch.as_tensor(transl, **f32)[:, None]
    shells = {p: tuple(torch.as_tensor(a, **f32) for a in e) for p, e in (avoid or {}).items()}
    frac = torch.linspace(0.2, 1.0, 5)[:, None]
    optimiser = torch.optim.Adam([delta], lr=0.05)
    for _ in range(iterations):
        optimiser.zero_grad()
        joints = posed_joints(rest, scene.parents, pose0 + delta * free, tr)[:, 0]
        loss = ((joints[who, which] - goal) ** 2).sum(-1).mean() + 1e-3 * (delta ** 2).sum(-1).mean()
        arm_points = {}
        for person, (centres, axes, radii) in shells.items():
            j = joints[person]
            tips = [j[22] + (j[22] - j[20]) * 0.8, j[23] + (j[23] - j[21]) * 0.8]
            bones = [(j[16], j[18]), (j[18], j[20]), (j[20], j[22]), (j[22], tips[0]),
                     (j[17], j[19]), (j[19], j[21]), (j[21], j[23]), (j[23], tips[1])]
            pts = arm_points[person] = torch.cat([a + (b - a) * frac for a, b in bones])  # (M, 3)
            local = torch.einsum("kij,mkj->mki", axes, pts[:, None] - centres) / (radii + arm_radius)
            inside = torch.relu(1.0 - local.norm(dim=-1))
            loss = loss + 10.0 * (inside ** 2).sum()
        if len(arm_points) == 2:  # the two people's arms must not cross through each other
            gap = torch.cdist(arm_points[0], arm_points[1])
            loss = loss + 10.0 * (torch.relu(1.4 * arm_radius - gap) ** 2).sum()
        loss.backward()
        optimiser.step()
    return (pose0 + delta * free)[:, 0].detach().double().numpy()


def _pair_layout(name: str, scene: _Scene, rng: np.random.Generator, iterations: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Key poses (2, 24, 3), headings (2,) and pelvis xy (2, 2) of the touching pair."""
    ta, tb = scene.torso[0], scene.torso[1]
    poses = np.stack([standing_pose(rng), standing_pose(rng)])
    lean = np.zeros(2)
    if name in ("hug", "dance_hold"):  # face to face along x: A at -x facing +x, B at +x facing -x
        headings = np.array([0.0, np.pi])
        gap, lean[:] = (0.004, 5.0) if name == "hug" else (0.08, 2.0)  # leaning in keeps the feet apart
        chest = scene.rest_joints[:2, 9, 1] - scene.rest_joints[:2, 0, 1]
        d = ta.chest_front + tb.chest_front + gap - float(np.sum(chest * np.sin(np.deg2rad(lean))))
        d = max(d, ta.waist_front + tb.waist_front + gap)
        side = 0.05 if name == "hug" else 0.08  # B a little to A's right, as people stand in a hold
        pelvis = np.array([[-d / 2, side / 2], [d / 2, -side / 2]])
        for i in range(2):  # heads turned and tilted to their own left, past each other
            poses[i, 12] = _rv("yz", [20, -8])
            poses[i, 15] = _rv("yz", [25, -10])
            poses[i, 1], poses[i, 2] = _rv("xy", [-4, 15]), _rv("xy", [-4, -15])  # toes out
    elif name == "arm_over_shoulder":  # side by side facing +x, B on A's right (-y)
        headings = np.array([0.0, 0.0])
        d = ta.chest_half_width + tb.chest_half_width + 0.11  # B's hanging left arm between them
        pelvis = np.array([[0.0, d / 2], [0.0, -d / 2]])
        # start with the arms that will reach across out of the way: A's right arm up, B's left back
        poses[0, 17] = _rv("z", -80)
        poses[1, 16] = (Rotation.from_euler("y", 50, degrees=True) * Rotation.from_euler("z", -50, degrees=True)).as_rotvec()
    else:
        raise MotionError(f"unknown procedural motion {name!r}; choose from {', '.join(PROCEDURAL_MOTIONS)}")
    orient = [Rotation.from_rotvec(global_orient(h)) for h in headings]
    key = poses.copy()
    for i in range(2):  # lean forward about the pelvis, feet kept flat
        key[i, 0] = (orient[i] * Rotation.from_euler("x", lean[i], degrees=True)).as_rotvec()
        key[i, 7] = key[i, 8] = _rv("x", -lean[i])
    left = [o.apply([1.0, 0.0, 0.0]) for o in orient]  # each person's left, world
    back = [-o.apply([0.0, 0.0, 1.0]) for o in orient]  # each person's back direction
    faces = scene.model.faces.cpu().numpy()
    posed = key
    # B towards A until the bodies touch, then the arms
    towards = pelvis[0] - pelvis[1]
    distance = float(np.linalg.norm(towards))
    pelvis[1] += towards * (1.0 - closest_approach(scene, posed, pelvis, towards / distance) / distance)
    transl = np.stack([scene.transl(i, pelvis[i]) for i in range(2)])
    joints = scene.joints(key, transl)
    for margin in (0.0, 0.03, 0.06, 0.09):  # open the arms until they no longer cut into the partner
        targets = _arm_targets(name, joints, scene.torso[:2], left, back, margin)
        avoid = {p: body_ellipsoids(scene.torso[1 - p], joints[1 - p], left[1 - p], back[1 - p]) for p in range(2)}
        start = key if name == "arm_over_shoulder" else reaching_start(key, targets)
        posed = solve_arms(scene, start, transl, targets, iterations, avoid)
        f = lambda v: model_tensor(scene.model, v)  # noqa: E731
        with torch.no_grad():
            verts = scene.model(f(scene.betas[:2]), f(posed[:, 0]), f(posed[:, 1:].reshape(2, 69)),
                                f(transl)).vertices.double().cpu().numpy()
        depth = pair_penetration(verts[0], verts[1], faces)
        if depth <= 0.01:
            break
    log.debug("%s: arms placed with margin %.2f m, key-pose interpenetration %.1f mm", name, margin,
              1000 * depth)
    return posed, headings, pelvis


def _arm_targets(name: str, joints: np.ndarray, torso: list[Torso], left: list, back: list,
                 margin: float) -> dict:
    """IK targets {(person, joint): world (3,)} for the touching arms, `margin` m further out."""
    ta, tb = torso
    x, up = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    m = margin
    targets = {}
    if name == "hug":  # A's arms over B's shoulders, B's arms around A's waist
        for side, (wrist, elbow) in ((1, (20, 18)), (-1, (21, 19))):
            across = side * left[0]  # A's left hand goes to B's right side, both at world side +left[0]
            shoulder = joints[1, 17 if side > 0 else 16]  # B's shoulder on that side
            targets[(0, elbow)] = shoulder + across * (0.06 + m) + back[1] * 0.04 + up * 0.10
            targets[(0, wrist)] = joints[1, 9] + across * 0.07 + back[1] * (tb.chest_back + 0.05 + m) + up * 0.10
            across_b = side * left[1]  # B's wrists behind A's mid back; the elbows go where they fit
            targets[(1, wrist)] = joints[0, 6] + across_b * 0.06 + back[0] * (ta.waist_back + 0.05 + m)
    elif name == "arm_over_shoulder":
        targets[(0, 21)] = joints[1, 17] + up * (0.035 + m) + back[1] * 0.02  # A's right hand on B's far shoulder
        targets[(1, 20)] = joints[0, 6] + back[0] * (ta.waist_back + 0.04 + m) + left[0] * (ta.waist_half_width * 0.6)
    else:  # dance hold: A's right hand on B's left shoulder blade, B's left hand on A's right shoulder
        targets[(0, 21)] = joints[1, 9] + left[1] * 0.08 + back[1] * (tb.chest_back + 0.04 + m)
        targets[(1, 20)] = joints[0, 17] + up * (0.09 + m) - left[0] * 0.03
        joined = 0.5 * (joints[0, 16] + joints[1, 17]) + left[0] * 0.32 + up * 0.05
        targets[(0, 20)] = joined - x * 0.06
        targets[(1, 21)] = joined + x * 0.06
        targets[(0, 18)] = joints[0, 16] + left[0] * 0.2 - up * 0.15 + x * 0.02
        targets[(1, 19)] = joints[1, 17] + left[0] * 0.2 - up * 0.15 - x * 0.02
    return targets


def _bystander(scene: _Scene, person: int, angle: float, t: np.ndarray, rng: np.random.Generator,
               config: ProceduralConfig) -> tuple[np.ndarray, np.ndarray]:
    """Poses (T, 24, 3) and translations (T, 3) of someone standing or walking at `angle` round the pair."""
    radius = rng.uniform(*config.bystander_radius_m)
    start = radius * np.array([np.cos(angle), np.sin(angle)])
    if rng.random() < 0.5:  # standing, facing roughly the pair
        heading = angle + np.pi + rng.normal(0, 0.4)
        poses = sway(standing_pose(rng), 2 * np.pi * t / 3.0, 1.5, rng.uniform(0, 2 * np.pi))
        pelvis = np.repeat(start[None], len(t), axis=0)
    else:  # walking past, tangent to the circle
        heading = angle + np.pi / 2 * rng.choice([-1, 1])
        step_hz = 1.8 * config.walk_speed_mps / 1.0
        poses = walking_pose(2 * np.pi * step_hz / 2 * t + rng.uniform(0, 2 * np.pi), rng)
        pelvis = start + config.walk_speed_mps * t[:, None] * np.array([np.cos(heading), np.sin(heading)])
    poses[:, 0] = global_orient(heading)
    transl = np.stack([scene.transl(person, p) for p in pelvis])
    return poses, transl


def _min_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest vertex-to-vertex distance between two meshes (V, 3)."""
    from scipy.spatial import cKDTree
    return float(cKDTree(b).query(a, k=1)[0].min())


def _swaying_pair(scene: _Scene, key: np.ndarray, headings: np.ndarray, pelvis: np.ndarray, phase: np.ndarray,
                  turn: np.ndarray, config: ProceduralConfig, centre=(0.0, 0.0), heading: float = 0.0
                  ) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Poses (T, 24, 3) and translations (T, 3) of a touching pair turning together about its centre,
    the pair's layout turned by `heading` and put at `centre` (world xy)."""
    all_poses, all_transl = [], []
    for i in range(2):
        poses = sway(key[i], phase, config.spine_sway_deg, offset=np.pi * i)
        angle = heading + turn
        xy = np.stack([[centre[0] + np.cos(a) * pelvis[i, 0] - np.sin(a) * pelvis[i, 1],
                        centre[1] + np.sin(a) * pelvis[i, 0] + np.cos(a) * pelvis[i, 1]] for a in angle])
        poses[:, 0] = [global_orient(headings[i] + a) for a in angle]
        all_poses.append(poses)
        all_transl.append(np.stack([scene.transl(i, p) for p in xy]))
    return all_poses, all_transl


def _group(model, betas: np.ndarray, name: str, people: int, t: np.ndarray, rng: np.random.Generator,
           config: ProceduralConfig, first: tuple[list, list]) -> tuple[list, list]:
    """The first pair's poses and translations extended to a close group of `people` (3 to 5): a second
    pair of the same motion beside the first (4, 5), someone standing beside them facing in (3, 5)."""
    poses, transl = list(first[0]), list(first[1])
    side = rng.uniform(0, 2 * np.pi)
    if people >= 4:
        sub = _Scene(model, betas[2:4])
        key, headings, pelvis = _pair_layout(name, sub, rng, config.ik_iterations)
        d = rng.uniform(*config.group_pair_distance_m)
        centre = d * np.array([np.cos(side), np.sin(side)])
        phase = 2 * np.pi * t / 3.0 + rng.uniform(0, 2 * np.pi)
        turn = np.deg2rad(config.sway_deg) * np.sin(phase)
        p, tr = _swaying_pair(sub, key, headings, pelvis, phase, turn, config, centre, rng.uniform(0, 2 * np.pi))
        poses += p
        transl += tr
    if people % 2 == 1:
        lone = _Scene(model, betas[people - 1:people])
        angle = side + np.pi + rng.uniform(-0.4, 0.4)       # opposite the second pair
        r = rng.uniform(*config.group_bystander_m)
        pose = sway(standing_pose(rng), 2 * np.pi * t / 3.0, 1.5, rng.uniform(0, 2 * np.pi))
        pose[:, 0] = global_orient(angle + np.pi + rng.normal(0, 0.3))
        poses.append(pose)
        transl.append(np.repeat(lone.transl(0, r * np.array([np.cos(angle), np.sin(angle)]))[None], len(t), 0))
    return poses, transl


def procedural_motion(name: str, *, people: int = 2, frames: int = 16, fps: float = 30.0, seed: int = 0,
                      body_model=None, config: ProceduralConfig = ProceduralConfig(), group: bool = False) -> Motion:
    """A short close-contact motion `name` (one of PROCEDURAL_MOTIONS) of 2 people plus bystanders.

    Args:
        people: 2 to 4; people beyond the touching pair stand or walk 1.6-2.4 m away. With `group`, 2 to
            5 in a close group: a second touching pair about 1 m from the first, and for an odd count one
            more person standing 0.7-0.85 m from the first pair's centre (all pushed apart where their
            meshes would cut into each other).
        frames, fps: length and rate; seed: betas, bystanders and small pose variations.
    Returns:
        Motion whose `info` holds the measured interpenetration (max over frames, metres) and the
        pair's per-frame smallest surface distance (contact).
    """
    if name not in PROCEDURAL_MOTIONS:
        raise MotionError(f"unknown procedural motion {name!r}; choose from {', '.join(PROCEDURAL_MOTIONS)}")
    if not 2 <= people <= (5 if group else 4):
        raise MotionError(f"procedural motion {name!r}: people must be 2 to {5 if group else 4}, got {people}")
    if frames < 1 or not fps > 0:
        raise MotionError(f"procedural motion {name!r}: needs frames >= 1 and fps > 0")
    model = resolve_body_model(body_model)
    rng = np.random.default_rng(seed)
    betas = sample_betas(people, seed, RetargetConfig())
    scene = _Scene(model, betas)
    key, headings, pelvis = _pair_layout(name, scene, rng, config.ik_iterations)
    t = np.arange(frames) / fps
    phase = 2 * np.pi * t / 3.0 + rng.uniform(0, 2 * np.pi)  # a 3 s sway
    turn = np.deg2rad(config.sway_deg) * np.sin(phase)  # the pair turning together about its centre
    all_poses, all_transl = _swaying_pair(scene, key, headings, pelvis, phase, turn, config)
    if group:
        all_poses, all_transl = _group(model, betas, name, people, t, rng, config, (all_poses, all_transl))
    else:
        base = rng.uniform(0, 2 * np.pi)
        for i in range(2, people):
            poses, transl = _bystander(scene, i, base + (i - 1) * 2 * np.pi / 3, t, rng, config)
            all_poses.append(poses)
            all_transl.append(transl)
    motion = Motion([PersonMotion(betas[i], p[:, 0], p[:, 1:].reshape(frames, 69), tr)
                     for i, (p, tr) in enumerate(zip(all_poses, all_transl))], fps, name, "procedural")
    return _settle(motion, model, config)


def _settle(motion: Motion, model, config: ProceduralConfig) -> Motion:
    """Feet on the floor, interpenetration resolved, figures recorded."""
    verts = motion_vertices(motion, model)
    transl = np.stack([p.transl for p in motion.people])
    lift = -verts[..., 2].min(axis=(1, 2))
    transl[..., 2] += lift[:, None]
    verts[..., 2] += lift[:, None, None]
    faces = model.faces.cpu().numpy()
    shifts, before, after = separate_people(verts, faces, config.penetration_tolerance_m)
    transl += shifts
    verts += shifts[:, :, None]
    gap = np.array([_min_distance(verts[0, f], verts[1, f]) for f in range(motion.num_frames)])
    info = {"penetration_max_m_before": float(before.max()), "penetration_max_m": float(after.max()),
            "contact_gap_max_m": float(gap.max()), "separation_max_m": float(np.linalg.norm(shifts, axis=-1).max())}
    log.info("%s: max interpenetration %.1f mm (before %.1f), pair gap <= %.1f mm", motion.name,
             1000 * after.max(), 1000 * before.max(), 1000 * gap.max())
    people = [p.with_poses(p.poses, transl[i]) for i, p in enumerate(motion.people)]
    return Motion(people, motion.fps, motion.name, motion.source, info)
