"""The initialisation stage as one object: windows of multi-view frames in, tracked SMPL people out.

`Initialiser.process_window` keeps its tracker (track ids, last skeletons) and each person's shape across
consecutive windows, so a ROS node can feed windows as they arrive. Per window: keypoints are validated
(NaN, zero score or out-of-image joints are missing) and undistorted, people are associated, triangulated
and tracked frame by frame, tracks are gap-filled and smoothed within the window, joints no two views saw
are filled (`init.completion`), and (with `fit_smpl`) SMPL is fitted to each person's joints over the
window, the filled joints left to the body model; shapes of known people stay fixed. Every published
person has all its joints and a per-joint confidence (`PersonPose.joint_confidence`): low where a joint
was filled rather than triangulated.
"""
from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np
import torch

from avatarpose_core.body import get_joint_set, load_body_model
from avatarpose_core.cameras.camera import Camera
from avatarpose_core.capture.frames import MultiViewFrame
from avatarpose_core.init.association import ViewGeometry, anchor_costs
from avatarpose_core.init.errors import InitError
from avatarpose_core.init.fit2d import Fit2DConfig, fit_smpl_to_2d
from avatarpose_core.init.sequence import TemporalConfig, clean_tracks, collect_tracks
from avatarpose_core.init.smpl_fit import SMPLFitConfig, fit_smpl_to_joints
from avatarpose_core.init.stitching import stitch_tracks
from avatarpose_core.init.tracking import MultiPersonTracker, TrackerConfig
from avatarpose_core.people import PeopleFrame, PersonPose

log = logging.getLogger(__name__)

SKELETON_JOINTS = {"body25": 25, "coco17": 17}


@dataclass(frozen=True)
class InitConfig:
    """Settings of the initialisation stage (see the module docstring)."""
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    temporal: TemporalConfig = field(default_factory=TemporalConfig)
    fit_smpl: bool = True
    smpl_fit: SMPLFitConfig = field(default_factory=SMPLFitConfig)
    refine_2d: bool = False                 # the paper's "SMPL fitted to 2D" baseline after the 3D fit
    fit_2d: Fit2DConfig = field(default_factory=Fit2DConfig)
    image_margin: float = 0.0               # keypoints up to this far outside the image are kept (pixels)
    # Joints published with a fitted person: "smpl24" (the body model's 24 joints, as the ground truth and
    # every output carry them, so they compare directly), another joint set name regressed from the fitted
    # mesh, or "skeleton" (the input detector's skeleton). People without a fit always carry the skeleton.
    output_joints: str = "smpl24"
    # torch CPU threads during the SMPL fits (0: leave torch's setting). The fits are small batches: more
    # threads only wait on each other, and where other work shares the cores (a live node, a shared
    # machine) they made a 16-frame window's fit 10x slower than one thread (14.9 s against 1.4 s).
    torch_threads: int = 1
    # With two or three cameras seeing people (in a window) a track whose detections its (less accurate) last
    # skeleton failed to claim
    # comes back as a new cluster further off than with more views: one within this distance (mean joint
    # distance, m) joins the track instead of starting a duplicate (TrackerConfig.duplicate_distance).
    sparse_duplicate_distance: float = 0.35
    # The window is a whole recording (the refiner's --offline): its fragments of one person are joined under
    # one id (`stitching.stitch_tracks`, gaps up to `tracker.identity.max_gap` frames), not only those that
    # the online re-finding caught (`online_frames`).
    stitch: bool = False


@contextmanager
def _torch_threads(threads: int) -> Iterator[None]:
    """torch's CPU thread count set to `threads` (> 0) for the block, then restored."""
    if threads <= 0 or threads == torch.get_num_threads():
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


class Initialiser:
    """Tracked 3D people (and SMPL fits) from per-view 2D keypoints, window after window."""

    def __init__(self, cameras: dict[str, Camera], config: InitConfig = InitConfig(), body_model=None):
        if not cameras:
            raise InitError("Initialiser: no cameras given")
        for name, cam in cameras.items():
            if not isinstance(cam, Camera) or cam.name != name:
                raise InitError(f"Initialiser: camera {name!r} must be a Camera named {name!r}")
        self.cameras = dict(cameras)
        self.names = list(cameras)
        self.config = config
        if config.fit_smpl and body_model is None:
            body_model = load_body_model()
        self.body_model = body_model
        if config.output_joints not in ("smpl24", "skeleton"):
            get_joint_set(config.output_joints)          # unknown names fail here, not mid-run
        self.geometry = ViewGeometry.from_cameras([cameras[n] for n in self.names])
        self.skeleton: str | None = None
        self.tracker: MultiPersonTracker | None = None
        self.betas: dict[int, np.ndarray] = {}
        self.bone_lengths: dict[int, np.ndarray] = {}     # per track, kept across windows
        self._confidence_map: dict[str, np.ndarray] = {}  # output joint set -> nearest skeleton joint
        t = config.tracker
        self._sparse_tracker = replace(t, duplicate_distance=max(t.duplicate_distance, config.sparse_duplicate_distance))
        self._warned: set[str] = set()

    def set_cameras(self, cameras: dict[str, Camera]) -> None:
        """Use `cameras` from the next window on: a known camera is replaced (its calibration changed), a new
        one is added (its calibration came late). Tracks live in 3D, so they are kept."""
        for name, cam in cameras.items():
            if not isinstance(cam, Camera) or cam.name != name:
                raise InitError(f"Initialiser: camera {name!r} must be a Camera named {name!r}")
        merged = {**self.cameras, **cameras}
        if merged.keys() == self.cameras.keys() and all(merged[n] == self.cameras[n] for n in merged):
            return
        self.cameras, self.names = merged, list(merged)
        self.geometry = ViewGeometry.from_cameras([merged[n] for n in self.names])
        if self.tracker is not None:
            self.tracker.geometry = self.geometry

    # --- input ------------------------------------------------------------------------------------
    def _warn_once(self, key: str, message: str, *args) -> None:
        if key not in self._warned:
            self._warned.add(key)
            log.warning(message, *args)

    def _view_arrays(self, frame: MultiViewFrame) -> list[np.ndarray]:
        """Per camera of `self.names`, (P, J, 3) undistorted (u, v, score); missing views are empty."""
        for name in frame.views:
            if name not in self.cameras:
                self._warn_once(f"unknown:{name}", "frame %d: camera %r has no calibration; ignored",
                                frame.index, name)
        out = []
        for name in self.names:
            view = frame.views.get(name)
            people = view.keypoints if view is not None else []
            if not people:
                out.append(np.zeros((0, SKELETON_JOINTS.get(self.skeleton or "", 0), 3)))
                continue
            for person in people:
                if self.skeleton is None:
                    if person.skeleton not in SKELETON_JOINTS:
                        raise InitError(f"frame {frame.index}, camera {name!r}: skeleton {person.skeleton!r} "
                                        f"is not supported (one of {sorted(SKELETON_JOINTS)})")
                    self.skeleton = person.skeleton
                if person.skeleton != self.skeleton or person.num_joints != SKELETON_JOINTS[self.skeleton]:
                    raise InitError(f"frame {frame.index}, camera {name!r}: keypoints of skeleton "
                                    f"{person.skeleton!r} ({person.num_joints} joints) in a {self.skeleton} stream")
            cam = self.cameras[name]
            if view.camera != cam:
                raise InitError(f"frame {frame.index}, camera {name!r}: the view's camera differs from the "
                                f"calibration the initialiser was built with")
            a = np.stack([p.as_array() for p in people]).astype(np.float64)         # (P, J, 3)
            uv = a[..., :2].reshape(-1, 2)
            ok = np.isfinite(uv).all(1) & (a[..., 2].reshape(-1) > 0)
            ok[ok] &= cam.in_image(uv[ok], margin=-self.config.image_margin)
            und = np.full_like(uv, np.nan)
            if ok.any():
                und[ok] = cam.undistort_points(uv[ok]) if cam.has_distortion else uv[ok]
            a[..., :2] = und.reshape(a.shape[:2] + (2,))
            a[..., 2] = np.where(ok.reshape(a.shape[:2]), a[..., 2], 0.0)
            out.append(a)
        return out

    # --- processing ---------------------------------------------------------------------------------
    def process_window(self, frames: list[MultiViewFrame]) -> list[PeopleFrame]:
        """Process consecutive frames (a window); returns one PeopleFrame per input frame."""
        if not frames:
            return []
        views = [self._view_arrays(f) for f in frames]
        if self.skeleton is None:                        # nobody seen yet: nothing to track
            return [PeopleFrame(f.index, f.stamp_ns, []) for f in frames]
        J = SKELETON_JOINTS[self.skeleton]
        views = [[v if v.shape[1] == J else np.zeros((0, J, 3)) for v in vs] for vs in views]
        if self.tracker is None:
            self.tracker = MultiPersonTracker(self.geometry, J, self.config.tracker)
        estimates = []
        for f, vs in zip(frames, views):
            # two or three cameras seeing people (a sparse rig, or one lost): the wider duplicate distance
            self.tracker.config = self._sparse_tracker if sum(len(v) > 0 for v in vs) <= 3 else self.config.tracker
            estimates.append(self.tracker.step(f.index, vs))
        # tentative tracks that the evidence did not confirm (clutter) are not people
        seq = collect_tracks(estimates, J, self.tracker.output_ids(frames[-1].index))
        if self.config.stitch:
            seq = stitch_tracks(seq, self.config.tracker.identity)
        seq = clean_tracks(seq, self.config.temporal, self.skeleton, self.bone_lengths)
        fits = self._fit(seq, views) if self.config.fit_smpl and len(seq.track_ids) else {}
        out = []
        for k, frame in enumerate(frames):
            people = []
            for t in np.nonzero(seq.present[:, k])[0]:
                tid = int(seq.track_ids[t])
                joints = seq.joints[t, k]
                if not np.isfinite(joints).any():
                    continue
                conf = float(np.clip(seq.confidence[t, k], 0.0, 1.0))
                joint_conf = seq.joint_confidence[t, k]
                if tid in fits:
                    fit, row, published, joint_set = fits[tid]
                    if joint_set != self.skeleton:
                        joint_conf = joint_conf[self._nearest_skeleton_joint(joint_set)]
                    people.append(PersonPose(tid, fit.betas[row], fit.global_orient[row, k], fit.body_pose[row, k],
                                             fit.transl[row, k], published[row, k], joint_set, conf,
                                             self.body_model.model_id, joint_conf))
                else:
                    people.append(PersonPose(tid, np.zeros(10), np.zeros(3), np.zeros(69),
                                             np.nanmean(joints, axis=0), joints, self.skeleton, conf, "",
                                             np.where(np.isfinite(joints).all(-1), joint_conf, 0.0)))
            out.append(PeopleFrame(frame.index, frame.stamp_ns, people))
        return out

    def _fit(self, seq, views) -> dict[int, tuple]:
        """SMPL fits of the window's tracks: {track id: (SMPLFit, row)}; known people keep their shape."""
        with _torch_threads(self.config.torch_threads):
            return self._fit_tracks(seq, views)

    def _fit_tracks(self, seq, views) -> dict[int, tuple]:
        fits: dict[int, tuple] = {}
        known = [t for t, tid in enumerate(seq.track_ids) if int(tid) in self.betas]
        new = [t for t, tid in enumerate(seq.track_ids) if int(tid) not in self.betas]
        for rows, fixed in ((known, True), (new, False)):
            if not rows:
                continue
            X = seq.joints[rows]
            C = seq.joint_confidence[rows]
            W = np.where(np.isfinite(X).all(-1), C, 0.0)
            betas = np.stack([self.betas[int(seq.track_ids[t])] for t in rows]) if fixed else None
            cfg = replace(self.config.smpl_fit, fit_shape=False) if fixed else self.config.smpl_fit
            fit = fit_smpl_to_joints(self.body_model, X, W, self.skeleton, cfg, betas=betas)
            if self.config.refine_2d:
                fit = fit_smpl_to_2d(self.body_model, [self.cameras[n] for n in self.names],
                                     self._track_keypoints(seq, rows, views), self.skeleton, fit,
                                     self.config.fit_2d, undistorted=True)
            published, joint_set = self._published_joints(fit)
            for r, t in enumerate(rows):
                tid = int(seq.track_ids[t])
                self.betas.setdefault(tid, fit.betas[r].copy())
                fits[tid] = (fit, r, published, joint_set)
        return fits

    def _published_joints(self, fit) -> tuple[np.ndarray, str]:
        """(P, F, J, 3) joints to publish with the fitted people, and their joint-set name."""
        if self.config.output_joints == "skeleton":
            return fit.joints, self.skeleton
        P, F = fit.global_orient.shape[:2]
        model = self.body_model
        dev, dt = model.v_template.device, model.v_template.dtype

        def flat(a: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(a.reshape(P * F, -1), dtype=dt, device=dev)
        with torch.no_grad():
            out = model(flat(np.repeat(fit.betas[:, None], F, axis=1)), flat(fit.global_orient),
                        flat(fit.body_pose), flat(fit.transl))
            joints = out.joints if self.config.output_joints == "smpl24" else \
                model.keypoints(out.vertices, out.joints, self.config.output_joints)
        return joints.double().cpu().numpy().reshape(P, F, -1, 3), self.config.output_joints

    def _nearest_skeleton_joint(self, joint_set: str) -> np.ndarray:
        """(J_out,) for each joint of `joint_set`, the detector skeleton's joint nearest it in the body
        model's rest pose: its confidence is the output joint's."""
        if joint_set not in self._confidence_map:
            model = self.body_model
            with torch.no_grad():
                zeros = lambda n: torch.zeros(1, n, dtype=model.v_template.dtype, device=model.v_template.device)  # noqa: E731
                out = model(zeros(10), zeros(3), zeros(69), zeros(3))
                ref = model.keypoints(out.vertices, out.joints, self.skeleton)[0].double().cpu().numpy()
                pub = out.joints[0] if joint_set == "smpl24" else model.keypoints(out.vertices, out.joints,
                                                                                   joint_set)[0]
            pub = pub.double().cpu().numpy()
            self._confidence_map[joint_set] = np.linalg.norm(pub[:, None] - ref[None], axis=-1).argmin(1)
        return self._confidence_map[joint_set]

    def _track_keypoints(self, seq, rows, views) -> np.ndarray:
        """(P, F, V, J, 3) 2D keypoints of each track: the detection nearest its projected joints."""
        J, V, F = seq.joints.shape[2], len(self.names), seq.joints.shape[1]
        out = np.zeros((len(rows), F, V, J, 3))
        cfg = self.config.tracker.association
        for r, t in enumerate(rows):
            for f in range(F):
                X = seq.joints[t, f]
                if not np.isfinite(X).any():
                    continue
                for v in range(V):
                    people = views[f][v]
                    if len(people) == 0:
                        continue
                    cost = anchor_costs(self.geometry, v, X[None], people, cfg)[0]
                    p = int(np.argmin(cost))
                    if cost[p] < cfg.anchor_threshold:
                        out[r, f, v] = people[p]
        return out
