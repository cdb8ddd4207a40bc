"""Derive the bundled open SMPL-format body model from Anny (MakeHuman/MPFB2 data), once, offline.

Run it in a separate environment holding anny (never a dependency of avatarpose itself):

    python -m venv /tmp/annyenv
    /tmp/annyenv/bin/pip install torch==2.13.0 anny==0.6.2 smplx==0.1.28 numpy==2.4.6 scipy==1.17.1 trimesh==5.2.5 rtree==1.4.1 fast-simplification==0.2.0
    ANNY_CACHE_DIR=/tmp/annycache /tmp/annyenv/bin/python -m avatarpose_core.body.build_open_model \
        --out avatarpose_core/body/data/open_smpl.npz

Steps: sample adult shapes; re-pose each to a T-pose with Anny's skinning weights; rotate axes to SMPL's
(Y up, facing +Z, left +x); group Anny's 104 bones into SMPL's 24 joints; keep the body piece and
decimate it; carry every sample and the weights over by closest-point barycentrics; PCA shape space
scaled so betas ~ N(0, 1); fit non-negative sum-to-one regressors for joints and keypoints.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path

import numpy as np
import torch
from scipy.optimize import nnls

from .joint_sets import SMPL24_NAMES, SMPL24_PARENTS
from .keypoint_regressors import LANDMARK_NAMES, compose_joint_set_regressors

logger = logging.getLogger("build_open_model")
MODEL_ID = "avatarpose_open_v1"
# SMPL joint -> the Anny bones it drives (weights summed) and the bones whose heads place the joint.
_SIDED = {
    "hip": (["upperleg01", "upperleg02"], ["upperleg01"]),
    "knee": (["lowerleg01", "lowerleg02"], ["lowerleg01"]),
    "ankle": (["foot"], ["foot"]),
    "foot": (["toe*"], ["toe1-1", "toe2-1", "toe3-1", "toe4-1", "toe5-1"]),
    "collar": (["clavicle", "shoulder01"], ["clavicle"]),
    "shoulder": (["upperarm01", "upperarm02"], ["upperarm01"]),
    "elbow": (["lowerarm01", "lowerarm02"], ["lowerarm01"]),
    "wrist": (["wrist", "metacarpal*"], ["wrist"]),
    "hand": (["finger*"], ["finger2-1", "finger3-1", "finger4-1", "finger5-1"]),
}
_CENTRAL = {
    "pelvis": (["root", "pelvis.L", "pelvis.R", "spine05"], ["root"]),
    "spine1": (["spine04", "spine03"], ["spine04"]),
    "spine2": (["spine02"], ["spine02"]),
    "spine3": (["spine01"], ["spine01"]),
    "neck": (["neck01", "neck02", "neck03"], ["neck01"]),
    "head": (["head", "eye.L", "eye.R"], ["head"]),
}
_ANNY_TO_SMPL_AXES = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # (x, y, z) -> (x, z, -y)


def _bone_groups(labels: list[str]) -> tuple[np.ndarray, list[list[int]]]:
    """(104, 24) one-hot bone -> SMPL joint, and for each joint the bones whose mean head places it."""
    def match(pattern: str, side: str) -> list[int]:
        suffix = f".{side}" if side else ""
        if pattern.endswith("*"):
            return [i for i, n in enumerate(labels) if n.startswith(pattern[:-1]) and n.endswith(suffix)]
        return [labels.index(pattern + suffix)]

    group = np.zeros((len(labels), 24))
    heads: list[list[int]] = []
    for j, name in enumerate(SMPL24_NAMES):
        side = {"left": "L", "right": "R"}.get(name.split("_")[0], "")
        key = name.split("_", 1)[1] if side else name
        drive, place = (_SIDED if side else _CENTRAL)[key]
        for pattern in drive:
            group[match(pattern, side), j] = 1.0
        heads.append([i for p in place for i in match(p, side)])
    if not np.allclose(group.sum(1), 1.0):
        missing = [labels[i] for i in np.flatnonzero(group.sum(1) != 1.0)]
        raise RuntimeError(f"Anny bones not mapped exactly once to an SMPL joint: {missing}")
    return group, heads


def _rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation taking direction a to direction b."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis, cos = np.cross(a, b), float(a @ b)
    skew = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + skew + skew @ skew / (1.0 + cos)


def _subtree(parents: list[int], root: int) -> list[int]:
    inside = {root}
    for i, p in enumerate(parents):  # parents precede children
        if p in inside:
            inside.add(i)
    return sorted(inside)


def _t_pose(vertices: np.ndarray, heads: np.ndarray, weights: np.ndarray, labels: list[str],
            parents: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Re-pose one A-pose sample (Anny axes) so both arms point straight sideways, by LBS."""
    transforms = np.tile(np.eye(4), (len(labels), 1, 1))
    for side, sign in (("L", 1.0), ("R", -1.0)):
        out = np.array([sign, 0.0, 0.0])
        shoulder, elbow, wrist = (labels.index(f"{b}.{side}") for b in ("upperarm01", "lowerarm01", "wrist"))
        rot_upper = _rotation_between(heads[elbow] - heads[shoulder], out)
        t_upper = np.eye(4)
        t_upper[:3, :3], t_upper[:3, 3] = rot_upper, heads[shoulder] - rot_upper @ heads[shoulder]
        transforms[_subtree(parents, shoulder)] = t_upper
        elbow_p = t_upper[:3, :3] @ heads[elbow] + t_upper[:3, 3]
        wrist_p = t_upper[:3, :3] @ heads[wrist] + t_upper[:3, 3]
        rot_fore = _rotation_between(wrist_p - elbow_p, out)
        t_fore = np.eye(4)
        t_fore[:3, :3], t_fore[:3, 3] = rot_fore, elbow_p - rot_fore @ elbow_p
        transforms[_subtree(parents, elbow)] = t_fore @ t_upper
    blended = np.einsum("vb,bij->vij", weights, transforms)
    posed = np.einsum("vij,vj->vi", blended[:, :3, :3], vertices) + blended[:, :3, 3]
    posed_heads = np.einsum("bij,bj->bi", transforms[:, :3, :3], heads) + transforms[:, :3, 3]
    return posed, posed_heads


def _random_posed(vertices: np.ndarray, joints: np.ndarray, weights: np.ndarray, seed: int) -> np.ndarray:
    """Each sample (S, V, 3) skinned on SMPL's tree in a random pose (N(0, 0.35 rad) per axis)."""
    from smplx.lbs import batch_rigid_transform, batch_rodrigues

    from .lbs import skin_points

    g = torch.Generator().manual_seed(seed)
    pose = 0.35 * torch.randn(len(vertices), 24, 3, generator=g, dtype=torch.float64)
    pose[:, 0] = 0.0
    rot = batch_rodrigues(pose.reshape(-1, 3)).reshape(len(vertices), 24, 3, 3)
    parents = torch.tensor(SMPL24_PARENTS)
    _, transforms = batch_rigid_transform(rot, torch.from_numpy(joints), parents, dtype=torch.float64)
    return skin_points(torch.from_numpy(vertices), torch.from_numpy(weights), transforms).numpy()


def _fit_convex_weights(sources: np.ndarray, targets: np.ndarray, candidates: np.ndarray) -> np.ndarray:
    """Non-negative, sum-to-one weights over `candidates` so that sources @ w ~ targets.

    sources: (S, V, 3) vertices; targets: (S, 3); candidates: (K,) vertex indices. Returns (V,).
    """
    a = sources[:, candidates, :].transpose(0, 2, 1).reshape(-1, len(candidates))
    b = targets.reshape(-1)
    lam = 10.0 * np.sqrt(len(b))
    w, _ = nnls(np.vstack([a, lam * np.ones((1, len(candidates)))]), np.append(b, lam), maxiter=5000)
    full = np.zeros(sources.shape[1])
    full[candidates] = w / w.sum()
    return full


def _decimate(vertices: np.ndarray, faces: np.ndarray, target_vertices: int):
    import fast_simplification
    import trimesh

    for reduction in np.linspace(1.0 - target_vertices / len(vertices), 0.3, 12):
        v, f = fast_simplification.simplify(vertices, faces, target_reduction=float(reduction))
        mesh = trimesh.Trimesh(v, f, process=True)
        if mesh.is_watertight and mesh.is_winding_consistent and mesh.euler_number == 2:
            return mesh
        logger.info("decimation at %.3f not watertight genus 0, retrying", reduction)
    raise RuntimeError("could not decimate the body to a watertight genus-0 mesh")


def build(num_samples: int, seed: int, target_vertices: int) -> tuple[dict[str, np.ndarray], dict]:
    try:
        import anny
        import trimesh
        from anny.shape_distribution import SimpleShapeDistribution
    except ImportError as exc:
        raise SystemExit(f"build_open_model needs anny==0.6.2 in a separate venv (see its docstring): {exc}")

    torch.manual_seed(seed)
    model = anny.Anny()
    labels, parents = list(model.bone_labels), [int(p) for p in model.bone_parents]
    weights = torch.zeros(model.template_vertices.shape[0], len(labels), dtype=torch.float64)
    weights.scatter_add_(1, model.vertex_bone_indices, model.vertex_bone_weights)
    weights = weights.numpy()
    group, head_bones = _bone_groups(labels)
    coco = anny.KeypointsRegressor.coco(model)
    coco_rows = coco.regression_weights.numpy()[[coco.labels.index(n) for n in LANDMARK_NAMES[:-1]]]

    adults = torch.distributions.Uniform(*torch.tensor([18.0, 70.0], dtype=torch.float64))  # morphological age
    _, phenotypes = SimpleShapeDistribution(model, morphological_age_distribution=adults).sample(num_samples)
    raw_vertices, raw_heads = [], []
    with torch.no_grad():
        for start in range(0, num_samples, 50):
            out = model(phenotype_kwargs={k: v[start:start + 50] for k, v in phenotypes.items()})
            for v, h in zip(out["rest_vertices"].numpy(), out["rest_bone_heads"].numpy()):
                v, h = _t_pose(v, h, weights, labels, parents)
                raw_vertices.append(v @ _ANNY_TO_SMPL_AXES.T)
                raw_heads.append(h @ _ANNY_TO_SMPL_AXES.T)
    raw_vertices, raw_heads = np.stack(raw_vertices), np.stack(raw_heads)
    joints = np.stack([raw_heads[:, idx].mean(1) for idx in head_bones], axis=1)  # (S, 24, 3)
    keypoints = np.einsum("kv,svc->skc", coco_rows, raw_vertices)  # (S, 23, 3)
    logger.info("sampled and re-posed %d shapes", num_samples)

    faces = model.get_triangular_faces().numpy()
    mean_raw = raw_vertices.mean(0)
    full = trimesh.Trimesh(mean_raw, faces, process=False)
    pieces = trimesh.graph.connected_components(full.face_adjacency, nodes=np.arange(len(faces)))
    body_faces = faces[max(pieces, key=len)]
    body_ids = np.unique(body_faces)
    body = trimesh.Trimesh(mean_raw[body_ids], np.searchsorted(body_ids, body_faces), process=False)
    dec = _decimate(body.vertices, body.faces, target_vertices)

    closest, _, tri = trimesh.proximity.closest_point(body, dec.vertices)
    bary = np.clip(trimesh.triangles.points_to_barycentric(body.triangles[tri], closest), 0.0, None)
    bary /= bary.sum(1, keepdims=True)
    corners = body_ids[body.faces[tri]]  # (Vd, 3) raw vertex ids

    def transfer(x: np.ndarray) -> np.ndarray:  # (..., V_raw, C) -> (..., Vd, C)
        return np.einsum("vk,...vkc->...vc", bary, x[..., corners, :])

    samples = transfer(raw_vertices)
    lbs_weights = transfer(weights @ group)
    lbs_weights /= lbs_weights.sum(1, keepdims=True)

    flat = samples.reshape(num_samples, -1)
    mean = flat.mean(0)
    _, sing, comps = np.linalg.svd(flat - mean, full_matrices=False)
    std = sing / np.sqrt(num_samples - 1)
    shapedirs = (comps[:10] * std[:10, None]).T.reshape(-1, 3, 10)
    v_template = mean.reshape(-1, 3)
    height_change = np.ptp(v_template[:, 1] + shapedirs[:, 1, 0]) - np.ptp(v_template[:, 1])
    if height_change < 0:  # beta 0 positive means taller
        shapedirs[:, :, 0] *= -1
    for k in range(1, 10):  # deterministic signs
        if shapedirs[:, :, k].flat[np.abs(shapedirs[:, :, k]).argmax()] < 0:
            shapedirs[:, :, k] *= -1
    betas = (flat - mean) @ shapedirs.reshape(-1, 10) / np.square(shapedirs.reshape(-1, 10)).sum(0)
    recon = (mean + betas @ shapedirs.reshape(-1, 10).T).reshape(samples.shape)

    def nearest(point: np.ndarray, k: int) -> np.ndarray:
        return np.argsort(np.linalg.norm(v_template - point, axis=1))[:k]

    J_regressor = np.stack([_fit_convex_weights(samples, joints[:, j], nearest(joints[:, j].mean(0), 256))
                            for j in range(24)])
    # keypoints must follow the pose too: fit them on rest and randomly posed samples
    num_posed = min(num_samples, 200)
    posed_raw = _random_posed(raw_vertices[:num_posed], joints[:num_posed], weights @ group, seed + 1)
    posed_samples, posed_keypoints = transfer(posed_raw), np.einsum("kv,svc->skc", coco_rows, posed_raw)
    fit_samples = np.concatenate([samples, posed_samples])
    fit_keypoints = np.concatenate([keypoints, posed_keypoints])
    landmarks = [_fit_convex_weights(fit_samples, fit_keypoints[:, k], nearest(keypoints[:, k].mean(0), 96))
                 for k in range(keypoints.shape[1])]
    crown_raw = body_ids[np.argmax(body.vertices[:, 1])]
    crown_point, _, crown_tri = trimesh.proximity.closest_point(dec, mean_raw[crown_raw][None])
    crown = np.zeros(len(v_template))
    crown[dec.faces[crown_tri[0]]] = trimesh.triangles.points_to_barycentric(
        dec.triangles[crown_tri], crown_point)[0]
    landmarks = np.stack(landmarks + [crown / crown.sum()])
    regressors = compose_joint_set_regressors(landmarks, J_regressor)

    vertex_ids = _smplx_vertex_ids(v_template, keypoints.mean(0), raw_vertices.mean(0), raw_heads.mean(0),
                                   weights, labels)
    kintree = np.stack([np.array(SMPL24_PARENTS), np.arange(24)])
    joint_err = np.linalg.norm(np.einsum("jv,svc->sjc", J_regressor, samples) - joints, axis=-1).mean(0)
    kp_err = np.linalg.norm(np.einsum("kv,svc->skc", landmarks[:-1], samples) - keypoints, axis=-1).mean(0)
    kp_posed_err = np.linalg.norm(np.einsum("kv,svc->skc", landmarks[:-1], posed_samples) - posed_keypoints,
                                  axis=-1).mean(0)
    info = {
        "source": f"anny {anny.__version__} (Apache-2.0, NAVER) with MakeHuman/MPFB2 data (CC0)",
        "seed": seed, "num_samples": num_samples, "num_vertices": len(v_template), "num_faces": len(dec.faces),
        "pca_variance_explained": (np.square(std[:10]).cumsum() / np.square(std).sum()).round(4).tolist(),
        "pca_mean_reconstruction_error_m": float(np.linalg.norm(recon - samples, axis=-1).mean()),
        "joint_regressor_mean_error_m": dict(zip(SMPL24_NAMES, joint_err.round(4).tolist())),
        "keypoint_regressor_mean_error_m": dict(zip(LANDMARK_NAMES, kp_err.round(4).tolist())),
        "keypoint_regressor_posed_mean_error_m": dict(zip(LANDMARK_NAMES, kp_posed_err.round(4).tolist())),
        "command": "python -m avatarpose_core.body.build_open_model " + " ".join(sys.argv[1:]),
    }
    arrays = {
        "v_template": v_template, "shapedirs": shapedirs,
        "posedirs": np.zeros((len(v_template), 3, 207)), "J_regressor": J_regressor,
        "weights": lbs_weights, "kintree_table": kintree, "f": np.asarray(dec.faces),
        "vertex_ids": np.array(list(vertex_ids.values())), "vertex_id_names": np.array(list(vertex_ids)),
        **{f"regressor_{k}": v for k, v in regressors.items()},
    }
    return arrays, info


def _smplx_vertex_ids(v_template, mean_keypoints, mean_raw, mean_heads, weights, labels) -> dict[str, int]:
    """Vertices smplx's VertexJointSelector reads (face, feet, finger tips), on this mesh."""
    def nearest(p: np.ndarray) -> int:
        return int(np.argmin(np.linalg.norm(v_template - p, axis=1)))

    names = {"nose": "nose", "reye": "right_eye", "leye": "left_eye", "rear": "right_ear", "lear": "left_ear",
             "LBigToe": "left_big_toe", "LSmallToe": "left_small_toe", "LHeel": "left_heel",
             "RBigToe": "right_big_toe", "RSmallToe": "right_small_toe", "RHeel": "right_heel"}
    ids = {k: nearest(mean_keypoints[LANDMARK_NAMES.index(v)]) for k, v in names.items()}
    dominant = weights.argmax(1)
    for side in ("l", "r"):
        for n, tip in enumerate(("thumb", "index", "middle", "ring", "pinky"), start=1):
            bone = labels.index(f"finger{n}-3.{side.upper()}")
            members = np.flatnonzero(dominant == bone)
            far = members[np.argmax(np.linalg.norm(mean_raw[members] - mean_heads[bone], axis=1))]
            ids[side + tip] = nearest(mean_raw[far])
    return ids


def write_npz(path: Path, arrays: dict[str, np.ndarray], info: dict) -> None:
    """Write float32 / int32 arrays plus metadata atomically (temp file, then rename)."""
    out = {}
    for k, v in arrays.items():
        v = np.asarray(v)
        out[k] = v.astype(np.float32) if v.dtype.kind == "f" else v.astype(np.int32) if v.dtype.kind in "iu" else v
    out["model_id"] = np.array(MODEL_ID)
    out["build_info"] = np.array(json.dumps(info))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **out)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="output .npz")
    parser.add_argument("--samples", type=int, default=600)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--vertices", type=int, default=7000, help="target vertex count after decimation")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    arrays, info = build(args.samples, args.seed, args.vertices)
    write_npz(args.out, arrays, info)
    logger.info("wrote %s (%.2f MB): %s", args.out, args.out.stat().st_size / 1e6, json.dumps(info, indent=1))


if __name__ == "__main__":
    main()
