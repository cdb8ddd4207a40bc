"""Per-frame multi-person 3D reconstruction with persistent track ids.

`MultiPersonTracker.step` runs one frame: tracks claim detections (association.claim_by_anchors), are
triangulated, claim again from their fresh 3D skeleton, then the remaining detections are clustered into new
people; a new cluster that lands on an existing person is merged into it rather than starting a track.
Joints a track cannot triangulate this frame keep its last estimate for up to `hold_frames` frames; a
joint its views fix only partly (two nearly opposite cameras) takes the missing direction from the track
(`prior_fusion`).

Identity (`stitching.py`): a new track is tentative until the evidence confirms it (`confirmed_ids`; callers
keep only confirmed tracks, `sequence.collect_tracks(..., keep=...)`), and a confirmed track that is lost is
remembered for `StitchConfig.online_frames`: a new person appearing where it would be now, with its limb
lengths, takes its id back instead of a new one.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from avatarpose_core.init.association import (
    AssociationConfig, Cluster, ViewGeometry, claim_by_anchors, cluster_free_people)
from avatarpose_core.init.prior_fusion import PriorFusionConfig, fuse_track_prior
from avatarpose_core.init.stitching import (
    StitchConfig, bone_lengths, bones_match, gap_distance, median_bones, plausible_bones, roots, stitch_radius,
    velocity)
from avatarpose_core.init.triangulation import TriangulationConfig, project, triangulate_robust

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrackerConfig:
    """Track life cycle and plausibility settings."""
    association: AssociationConfig = field(default_factory=AssociationConfig)
    triangulation: TriangulationConfig = field(default_factory=TriangulationConfig)
    max_missed: int = 10             # frames a track survives without being triangulated
    hold_frames: int = 5             # frames a missing joint keeps its last estimate
    min_joints: int = 6              # triangulated joints a person needs to count as seen
    duplicate_distance: float = 0.20 # a new cluster this close (mean joint distance, m) to a track joins it
    max_people: int | None = None    # keep at most this many people per frame (the best supported)
    identity: StitchConfig = field(default_factory=StitchConfig)   # confirmation and re-finding lost tracks
    # a track's joints fix what its views leave weak (opposite cameras): `prior_fusion`
    prior_fusion: PriorFusionConfig = field(default_factory=PriorFusionConfig)


@dataclass
class Track:
    """A tracked person: `joints (J, 3)` latest estimate, `age (J,)` frames since each joint was measured."""
    track_id: int
    joints: np.ndarray
    age: np.ndarray
    last_frame: int
    hits: int = 1
    confirmed: bool = False
    well_seen: int = 0               # frames seen by enough views to count as evidence (StitchConfig.min_views)
    fully_seen: int = 0              # frames seen by every camera that detected anybody
    first_frame: int = -1
    root_frames: list[int] = field(default_factory=list)      # recent frames and roots (velocity)
    root_history: list[np.ndarray] = field(default_factory=list)
    bone_history: list[np.ndarray] = field(default_factory=list)  # recent limb lengths (plausibility)

    def observe(self, frame: int, X: np.ndarray, well_seen: bool, fully_seen: bool, keep: int) -> None:
        """Record one frame's evidence: enough views or all, root position, limb lengths (the last `keep`)."""
        self.well_seen += int(well_seen)
        self.fully_seen += int(fully_seen)
        r = roots(X)
        if np.isfinite(r).all():
            self.root_frames.append(frame)
            self.root_history.append(r)
        self.bone_history.append(bone_lengths(X))
        del self.root_frames[:-keep], self.root_history[:-keep], self.bone_history[:-4 * keep]

    def bones(self) -> np.ndarray:
        return median_bones(np.array(self.bone_history)) if self.bone_history else np.zeros(0)

    def anchor(self) -> np.ndarray:
        """(J, 3) skeleton used to claim detections in the next frame (held joints included)."""
        return self.joints


@dataclass
class PersonEstimate:
    """One person in one frame: `joints (J, 3)` (NaN if unknown), `support (J,)` summed inlier confidence,
    `num_views` views that contributed, `confidence` in [0, 1]."""
    track_id: int
    joints: np.ndarray
    support: np.ndarray
    num_views: int
    confidence: float


class MultiPersonTracker:
    """Association + robust triangulation + tracking over a stream of frames with fixed cameras."""

    def __init__(self, geometry: ViewGeometry, num_joints: int, config: TrackerConfig = TrackerConfig()):
        self.geometry = geometry
        self.num_joints = num_joints
        self.config = config
        self.tracks: list[Track] = []
        self.lost: list[Track] = []          # confirmed tracks lost for less than identity.online_frames
        self.confirmed_ids: set[int] = set()
        self._next_id = 0
        self._detecting = 0
        self._frame = 0
        self.start_frame: int | None = None  # the first frame stepped: the stream's start

    def _triangulate(self, clusters: list[Cluster], views: list[np.ndarray],
                     candidates: list[list[np.ndarray]] | None = None, fuse: bool = True):
        """Robust triangulation of every cluster: points (C, J, 3), support (C, J), inliers (C, J, V).

        With `candidates` (per view, per joint, (n, 3) rows (u, v, score) of all detections of that joint,
        grouped or not), a joint's missing or rejected views are filled with the candidate nearest to its
        projection if within the inlier threshold, and the joint is triangulated again: this recovers
        joints the 2D grouping gave to the wrong person or dropped.
        """
        V, J, C = len(views), self.num_joints, len(clusters)
        uv = np.full((C, J, V, 2), np.nan)
        w = np.zeros((C, J, V))
        for c, cluster in enumerate(clusters):
            for v, p in cluster.members.items():
                uv[c, :, v] = views[v][p, :, :2]
                w[c, :, v] = views[v][p, :, 2]
        geom, tcfg = self.geometry, self.config.triangulation
        prior = np.full((C, J, 3), np.nan)
        age = np.full((C, J), np.nan)       # NaN: a tentative track, whose joints are no evidence yet
        for c, cluster in enumerate(clusters):
            if 0 <= cluster.track < len(self.tracks):
                track = self.tracks[cluster.track]
                prior[c] = track.joints
                if track.confirmed:
                    age[c] = track.age + (self._frame - track.last_frame - 1)
        prior, age = prior.reshape(-1, 3), age.reshape(-1)
        tri = triangulate_robust(geom.P, geom.focal, uv.reshape(-1, V, 2), w.reshape(-1, V), tcfg, prior)
        if candidates is not None and C:
            X = tri.points.reshape(C, J, 3)
            inl = tri.inliers.reshape(C, J, V)
            changed = False
            for v in range(V):
                cand = [c for c in candidates[v][:J]]
                if not any(len(c) for c in cand):
                    continue
                rows_all = np.concatenate(cand)                                   # (N, 3)
                label = np.repeat(np.arange(len(cand)), [len(c) for c in cand])    # joint of each candidate
                proj, depth = project(geom.P[v:v + 1], X)                        # (C, J, 1, 2)
                proj, depth = proj[:, :, 0], depth[:, :, 0]
                d = np.linalg.norm(proj[:, :, None] - rows_all[None, None, :, :2], axis=-1)   # (C, J, N)
                d = np.where(label[None, None] == np.arange(J)[None, :, None], d, np.inf)
                k = np.argmin(d, axis=-1)                                        # (C, J)
                dist = np.take_along_axis(d, k[..., None], -1)[..., 0] * np.abs(depth) / geom.focal[v]
                fill = (~inl[:, :, v] & np.isfinite(X).all(-1) & (depth > 0)
                        & (dist < tcfg.inlier_threshold))
                if fill.any():
                    uv[:, :, v][fill] = rows_all[k[fill], :2]
                    w[:, :, v][fill] = rows_all[k[fill], 2]
                    changed = True
            if changed:
                tri = triangulate_robust(geom.P, geom.focal, uv.reshape(-1, V, 2), w.reshape(-1, V), tcfg, prior)
        if fuse:
            tri = self._fuse_prior(uv.reshape(-1, V, 2), w.reshape(-1, V), tri, prior, age)
        return tri.points.reshape(C, J, 3), tri.support.reshape(C, J), tri.inliers.reshape(C, J, V)

    def _fuse_prior(self, uv: np.ndarray, w: np.ndarray, tri, prior: np.ndarray, age: np.ndarray):
        """`tri` with the track's help where the views fix a point only partly (the priors of confirmed
        tracks only: `age` NaN elsewhere)."""
        if not np.isfinite(age).any():
            return tri
        geom, tcfg = self.geometry, self.config.triangulation
        trusted = np.where(np.isfinite(age)[:, None], prior, np.nan)
        person = np.repeat(np.arange(len(uv) // self.num_joints), self.num_joints)
        return fuse_track_prior(geom, uv, w, tri, trusted, age, tcfg.inlier_threshold,
                                self.config.prior_fusion, person)

    def step(self, frame: int, views: list[np.ndarray],
             candidates: list[list[np.ndarray]] | None = None) -> list[PersonEstimate]:
        """Process one frame.

        Args:
            frame: frame index (increasing); views: per camera of the geometry, (P_v, J, 3) rows
                (u, v, score) of undistorted pixels, score 0 for missing joints.
            candidates: optionally, per view and joint, every detected candidate (n, 3) (bottom-up
                detectors give them), used to complete joints (see `_triangulate`).
        Returns:
            the people seen or held this frame, with persistent track ids.
        """
        cfg = self.config
        self._frame = frame
        self.start_frame = frame if self.start_frame is None else self.start_frame
        self._detecting = sum(len(p) > 0 for p in views)     # views that detected anybody this frame
        taken = [np.zeros(len(p), dtype=bool) for p in views]
        clusters = [Cluster(track=t) for t in range(len(self.tracks))]
        if self.tracks:
            anchors = np.stack([t.anchor() for t in self.tracks])
            claim_by_anchors(self.geometry, views, anchors, taken, clusters, cfg.association,
                             np.arange(len(self.tracks)))
            X, _, _ = self._triangulate(clusters, views, fuse=False)     # only to claim again: no need
            fresh = np.where(np.isfinite(X), X, anchors)
            claim_by_anchors(self.geometry, views, fresh, taken, clusters, cfg.association,
                             np.arange(len(self.tracks)))
            for c in clusters:                    # a track seen by one view cannot be triangulated
                if len(c.members) == 1:
                    (v, p), = c.members.items()
                    taken[v][p] = False
                    c.members.clear()
        new = cluster_free_people(self.geometry, views, taken, cfg.association)
        everyone = clusters + new
        if not everyone:
            X = np.zeros((0, self.num_joints, 3))
            support = np.zeros((0, self.num_joints))
        else:
            X, support, _ = self._triangulate(everyone, views, candidates)
        seen = np.isfinite(X).all(-1).sum(-1) >= cfg.min_joints
        n_tracks = len(clusters)
        # new clusters that land on a tracked person join it (its claims missed some views)
        for k in range(n_tracks, len(everyone)):
            if not seen[k]:
                continue
            best, best_d = -1, cfg.duplicate_distance
            for t in range(n_tracks):
                ref = X[t] if seen[t] else self.tracks[t].joints
                both = np.isfinite(ref).all(-1) & np.isfinite(X[k]).all(-1)
                if both.sum() >= cfg.min_joints:
                    d = float(np.linalg.norm(ref[both] - X[k][both], axis=-1).mean())
                    if d < best_d:
                        best, best_d = t, d
            if best >= 0:
                if not set(everyone[best].members) & set(everyone[k].members):
                    everyone[best].members.update(everyone[k].members)
                    Xm, sm, _ = self._triangulate([everyone[best]], views, candidates)
                    X[best], support[best] = Xm[0], sm[0]
                elif not seen[best]:
                    everyone[best].members = dict(everyone[k].members)
                    X[best], support[best] = X[k], support[k]
                seen[best] = np.isfinite(X[best]).all(-1).sum() >= cfg.min_joints
                seen[k] = False
        revived = self._refind(frame, X, support, seen, everyone, n_tracks)
        out: list[PersonEstimate] = []
        survivors: list[Track] = []
        for t, track in enumerate(self.tracks):
            if seen[t]:
                self._update(track, frame, X[t], len(everyone[t].members))
            if frame - track.last_frame <= cfg.max_missed:
                survivors.append(track)
                if seen[t]:
                    out.append(self._estimate(track, support[t], everyone[t]))
            elif track.confirmed:
                self.lost.append(track)
        for k in range(n_tracks, len(everyone)):
            if k in revived:
                track = revived[k]
                self.lost.remove(track)
                self._update(track, frame, X[k], len(everyone[k].members))
                log.debug("frame %d: track %d re-found after %d frames", frame, track.track_id,
                          frame - track.root_frames[-2] if len(track.root_frames) > 1 else 0)
            elif seen[k]:
                track = Track(self._next_id, X[k].copy(), np.where(np.isfinite(X[k]).all(-1), 0, 10 ** 6),
                              frame)
                self._next_id += 1
                track.first_frame = frame
                self._observe(track, frame, X[k], len(everyone[k].members))
                log.debug("frame %d: new track %d from views %s", frame, track.track_id, everyone[k].members)
            else:
                continue
            survivors.append(track)
            out.append(self._estimate(track, support[k], everyone[k]))
        self.tracks = survivors
        self.lost = [t for t in self.lost if frame - t.last_frame <= cfg.identity.online_frames]
        if cfg.max_people is not None and len(out) > cfg.max_people:
            out = sorted(out, key=lambda e: -e.confidence)[:cfg.max_people]
        return out

    def output_ids(self, last_frame: int) -> set[int]:
        """Ids to publish at the end of a window ending at `last_frame`: the confirmed tracks, and tentative
        ones that began too recently to be confirmed but were seen, in every frame since, by every camera that
        detected anybody (the evidence the latency allows: less time, so all views; clutter that a few views
        agree on is not), or, where they began with the stream (no track could be older), by `min_views`.
        A tentative track published is confirmed from then on, so that a person does not blink out of the
        output in the frame its youth ends."""
        icfg = self.config.identity
        for track in self.tracks:
            span = last_frame - track.first_frame + 1
            evidence = track.well_seen if track.first_frame == self.start_frame else track.fully_seen
            if not track.confirmed and track.last_frame == last_frame and span < icfg.min_frames \
                    and evidence == span and plausible_bones(track.bones(), icfg):
                track.confirmed = True
                self.confirmed_ids.add(track.track_id)
        return set(self.confirmed_ids)

    def _update(self, track: Track, frame: int, X: np.ndarray, views: int) -> None:
        measured = np.isfinite(X).all(-1)
        gap = frame - track.last_frame
        track.age = np.where(measured, 0, track.age + gap)
        held = ~measured & (track.age <= self.config.hold_frames)
        track.joints = np.where(measured[:, None], X, np.where(held[:, None], track.joints, np.nan))
        track.last_frame = frame
        track.hits += 1
        self._observe(track, frame, X, views)

    def _observe(self, track: Track, frame: int, X: np.ndarray, views: int) -> None:
        """Record a frame's evidence and confirm the track once it is enough (`StitchConfig`)."""
        icfg = self.config.identity
        V = len(self.geometry.names)
        track.observe(frame, X, views >= min(icfg.min_views, V), views >= self._detecting, icfg.velocity_frames)
        if not track.confirmed and track.well_seen >= icfg.min_frames and plausible_bones(track.bones(), icfg):
            track.confirmed = True
            self.confirmed_ids.add(track.track_id)

    def _refind(self, frame: int, X: np.ndarray, support: np.ndarray, seen: np.ndarray, everyone: list[Cluster],
                n_tracks: int) -> dict[int, Track]:
        """Give new people the ids of confirmed tracks they continue (where those would be now, same limbs).

        A track still alive but unseen this frame takes the new cluster over (in place, in `everyone`, `X`,
        `support`, `seen`); a lost one is returned as {cluster index: track} for `step` to revive.
        """
        icfg = self.config.identity
        new = [k for k in range(n_tracks, len(everyone)) if seen[k]]
        if not new:
            return {}
        options = [(t, track) for t, track in enumerate(self.tracks) if track.confirmed and not seen[t]]
        options += [(-1, track) for track in self.lost]
        pairs = []
        for k in new:
            root_k = roots(X[k])
            if not np.isfinite(root_k).all():
                continue
            bones_k = bone_lengths(X[k])
            for t, track in options:
                if not track.root_frames:
                    continue
                gap = frame - track.root_frames[-1]
                v = velocity(np.array(track.root_frames), np.array(track.root_history), icfg)
                d = gap_distance(track.root_frames[-1], track.root_history[-1], v, frame, root_k, np.zeros(3))
                if d < stitch_radius(gap, icfg) and bones_match(track.bones(), bones_k, icfg):
                    pairs.append((d, k, t, track))
        revived: dict[int, Track] = {}
        used_k, used_track = set(), set()
        for d, k, t, track in sorted(pairs, key=lambda p: p[0]):
            if k in used_k or id(track) in used_track:
                continue
            used_k.add(k)
            used_track.add(id(track))
            if t >= 0:
                everyone[t].members = dict(everyone[k].members)
                X[t], support[t] = X[k], support[k]
                seen[t], seen[k] = True, False
            else:
                revived[k] = track
        return revived

    def _estimate(self, track: Track, support: np.ndarray, cluster: Cluster) -> PersonEstimate:
        measured = np.isfinite(track.joints).all(-1)
        conf = float(np.clip(np.nan_to_num(support).sum() / max(len(support), 1) / 2.0, 0.0, 1.0))
        return PersonEstimate(track.track_id, track.joints.copy(), np.nan_to_num(support) * measured,
                              len(cluster.members), conf)
