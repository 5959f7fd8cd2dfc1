"""What a glTF player shows: a .glb's skinned, morphed meshes evaluated at a time, in numpy.

The reference for round trips (tests, and the exporter's own check of a file against the
Animator): node TRS from the animation sampled at `time` (STEP and LINEAR samplers), joint
matrices times inverse bind matrices, morph targets weighted, then linear blend skinning, as
the glTF 2.0 specification defines them (sections 3.7.3 and 3.11).
"""
from __future__ import annotations

import numpy as np

from .gltf import Glb


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _trs(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], float).reshape(4, 4).T
    m = np.eye(4)
    m[:3, :3] = _quat_matrix(node.get("rotation", [0, 0, 0, 1])) * np.asarray(node.get("scale", [1, 1, 1]), float)
    m[:3, 3] = node.get("translation", [0, 0, 0])
    return m


def _sample(glb: Glb, sampler: dict, time: float, width: int) -> np.ndarray:
    """A sampler's value at `time` (STEP: the last key at or before it; LINEAR: interpolated)."""
    times = glb.accessor(sampler["input"]).astype(np.float64)
    values = glb.accessor(sampler["output"]).astype(np.float64).reshape(len(times), -1)
    t = float(time)
    k = int(np.searchsorted(times, t, side="right")) - 1
    if k < 0:
        return values[0]
    if k >= len(times) - 1 or sampler.get("interpolation", "LINEAR") == "STEP":
        return values[min(k, len(times) - 1)]
    f = (t - times[k]) / (times[k + 1] - times[k])
    v = values[k] * (1 - f) + values[k + 1] * f
    if width == 4:  # rotations: normalised lerp is close to slerp between nearby keys
        v /= np.linalg.norm(v)
    return v


def pose_nodes(glb: Glb, animation: int | None = 0, time: float = 0.0) -> tuple[list[dict], dict[int, np.ndarray]]:
    """The nodes with animation `animation` applied at `time`, and mesh node -> its morph weights."""
    nodes = [dict(n) for n in glb.json.get("nodes", [])]
    weights = {}
    anims = glb.json.get("animations", [])
    if animation is not None and anims:
        anim = anims[animation]
        for channel in anim["channels"]:
            target = channel["target"]
            path, node = target["path"], target["node"]
            sampler = anim["samplers"][channel["sampler"]]
            width = {"translation": 3, "rotation": 4, "scale": 3}.get(path, 0)
            value = _sample(glb, sampler, time, width)
            if path == "weights":
                weights[node] = value
            else:
                nodes[node][path] = value.tolist()
                nodes[node].pop("matrix", None)
    return nodes, weights


def world_matrices(nodes: list[dict]) -> list[np.ndarray]:
    """Each node's world matrix (4x4)."""
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    out: list[np.ndarray | None] = [None] * len(nodes)

    def world(i: int) -> np.ndarray:
        if out[i] is None:
            local = _trs(nodes[i])
            out[i] = world(parent[i]) @ local if i in parent else local
        return out[i]

    return [world(i) for i in range(len(nodes))]


def sample_meshes(glb: Glb, time: float = 0.0, animation: int | None = 0) -> dict[str, np.ndarray]:
    """Mesh node name -> its vertices (r, 3) in world space (metres) at `time`, as a glTF player shows them."""
    nodes, weights = pose_nodes(glb, animation, time)
    worlds = world_matrices(nodes)
    out = {}
    for i, node in enumerate(nodes):
        if "mesh" not in node:
            continue
        mesh = glb.json["meshes"][node["mesh"]]
        w = weights.get(i, np.asarray(node.get("weights", mesh.get("weights", [])), float))
        for primitive in mesh["primitives"][:1]:
            attributes = primitive["attributes"]
            p = glb.accessor(attributes["POSITION"]).astype(np.float64)
            for k, target in enumerate(primitive.get("targets", [])):
                if k < len(w) and w[k] != 0.0 and "POSITION" in target:
                    p += w[k] * glb.accessor(target["POSITION"]).astype(np.float64)
            if "skin" in node:
                skin = glb.json["skins"][node["skin"]]
                ibm = glb.accessor(skin["inverseBindMatrices"]).astype(np.float64).reshape(-1, 4, 4).transpose(0, 2, 1)
                joint_m = np.stack([worlds[j] @ ibm[k] for k, j in enumerate(skin["joints"])])
                joints = glb.accessor(attributes["JOINTS_0"]).astype(np.int64)
                jw = glb.accessor(attributes["WEIGHTS_0"]).astype(np.float64)
                blend = np.einsum("nk,nkij->nij", jw, joint_m[joints])
                p = np.einsum("nij,nj->ni", blend[:, :3, :3], p) + blend[:, :3, 3]
            else:
                m = worlds[i]
                p = p @ m[:3, :3].T + m[:3, 3]
            out[node.get("name", str(i))] = p
    return out
