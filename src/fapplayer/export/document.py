"""A face's LinearRig (and a stream's frames fitted to it) as a glTF 2.0 document.

Layout (docs/gltf.md says it for users):
- one mesh and one node per drawn part, named after the part; the first n vertices of a mesh
  are the part's n vertices in its own order (positions in the face's units, cm); vertices a
  uv seam splits follow them, and `extras.seam_vertices` names the part vertex each copies;
- a skeleton under the node "fapplayer", which scales centimetres to glTF's metres: joints
  base, neck, head, jaw (and the jaw's copies in the base and neck frames), l_eye, r_eye
  (linear.py); every mesh is skinned to it;
- per mesh, the morph targets that move it (`extras.targetNames`), sparse;
- cameras "front", "three-quarter" and "profile" framed as `fapplayer play` frames them at 4:3;
- with a stream, one animation: STEP keys at the stream's frame times (float32, rounded down so
  that a player sampling at exactly k / fps finds frame k), plus a last key at the stream's end;
- `extras.fapplayer` at the top: units, FAPU, what each target stands for, the joints, the
  lighting of the offline renderer (for the viewer), the stream's timing and its audio.
"""
from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

from ..face.model import FacePart
from ..mpeg4 import FAPS
from .gltf import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, Gltf
from .linear import JOINTS, FrameFit, LinearRig, invert, skin_influences

#: glTF is in metres, the face in centimetres.
METRES_PER_UNIT = 0.01
#: A joint's parent, and the point its node stands at (a key of LinearRig.pivots).
PARENT = {"base": None, "neck": "base", "head": "neck", "jaw_base": "base", "jaw_neck": "neck", "jaw": "head",
          "l_eye": "head", "r_eye": "head"}
#: The aspect ratio the cameras are framed for (play's default 640x480).
CAMERA_ASPECT = 4.0 / 3.0


@dataclass
class SeamSplit:
    """A part's vertices as a glTF mesh needs them: one texture coordinate per vertex."""

    vertex_of: np.ndarray  # (r,) part vertex of each mesh vertex; the first n are 0..n-1
    uv: np.ndarray | None  # (r, 2) glTF texture coordinates (origin top-left)
    faces: np.ndarray  # (t, 3) into the mesh vertices


def split_seams(part: FacePart) -> SeamSplit:
    """The part's render arrays reordered so that mesh vertex i is part vertex i for i < n."""
    arrays = part.render_arrays()
    n = len(part.vertices)
    index = np.asarray(arrays.vertex_index, np.int64)
    if arrays.uv is None:
        return SeamSplit(np.arange(n), None, np.asarray(part.faces, np.int64))
    # The first render vertex of each part vertex takes its slot; the other copies go after.
    first = np.full(n, -1, np.int64)
    order = np.arange(len(index))[::-1]
    first[index[order]] = order  # written last to first: the first copy wins
    slot = np.empty(len(index), np.int64)
    is_first = first[index] == np.arange(len(index))
    slot[is_first] = index[is_first]
    extra = np.flatnonzero(~is_first)
    slot[extra] = n + np.arange(len(extra))
    vertex_of = np.concatenate([np.arange(n), index[extra]])
    uv = np.zeros((len(vertex_of), 2))
    uv[slot] = arrays.uv
    uv[:, 1] = 1.0 - uv[:, 1]  # FacePart's origin is the image's bottom-left, glTF's its top-left
    return SeamSplit(vertex_of, uv, slot[np.asarray(arrays.faces, np.int64)])


def quaternion(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of a rotation matrix, w >= 0."""
    m = np.asarray(r, float)
    t = np.trace(m)
    if t > 0:
        s = 2.0 * np.sqrt(t + 1.0)
        q = np.array([(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s])
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = np.zeros(4)
        q[i] = 0.25 * s
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
        q[3] = (m[k, j] - m[j, k]) / s
    q /= np.linalg.norm(q)
    return -q if q[3] < 0 else q


def key_times(times: np.ndarray) -> np.ndarray:
    """float32 key times, each the largest float32 not after its time (float64), so that a STEP
    key sampled at exactly its time shows its own frame, not the one before."""
    t = np.asarray(times, np.float64)
    out = t.astype(np.float32)
    late = out.astype(np.float64) > t
    out[late] = np.nextafter(out[late], np.float32(-np.inf))
    return out


def _png(image) -> bytes:
    buffer = io.BytesIO()
    image.save(buffer, format="PNG")  # optimize=True: 1.5 s more on the built-in head, 4 % smaller
    return buffer.getvalue()


def _roughness(shininess: float) -> float:
    # Blinn-Phong exponent to GGX roughness: alpha^2 = 2 / (s + 2), roughness = sqrt(alpha).
    return float(np.clip((2.0 / (shininess + 2.0)) ** 0.25, 0.0, 1.0))


class DocumentBuilder:
    """Builds the glTF of a LinearRig: meshes, skin, cameras, and (optionally) one animation."""

    def __init__(self, rig: LinearRig):
        self.rig = rig
        self.face = rig.animator.face
        from ..render.surfaces import seen_inside

        self.inside = seen_inside(self.face)  # an unlined mouth's skin: both sides drawn, as play draws it
        self.doc = Gltf()
        self.doc.json["asset"]["generator"] = "fapplayer"
        self.nodes: dict[str, int] = {}
        self.mesh_nodes: dict[str, int] = {}
        self.mesh_targets: dict[str, list[int]] = {}  # part -> indices of rig targets its mesh holds
        self.splits = {p.name: split_seams(self.face.parts[p.name]) for p in rig.parts}
        self.images: dict[int, int] = {}  # id() of a PIL image -> its glTF image (both irises share one)
        # The targets written: the rig's, or their split for Blender (split_signs).
        self.targets = rig.targets
        self.entries = list(rig.target_list)
        self.values = np.array([t.value for t in self.entries])  # the FAP value weight 1 stands for
        self.target_names = [self._target_name(t) for t in self.entries]

    # ---------------------------------------------------------------- pieces
    @staticmethod
    def _target_name(t, sign: str = "") -> str:
        if t.kind == "residual":
            return f"residual {t.label}{sign}"
        side = {1.0: "+", -1.0: "-", 0.0: ""}[t.side]
        kind = " corrective" if t.kind == "corrective" else ""
        return f"FAP{t.fap} {FAPS[t.fap - 1].name}{side}{kind}{sign}"

    def skeleton(self) -> int:
        """The joint nodes under the root node; returns the root's index."""
        pivots = self.rig.pivots
        children: dict[str | None, list[str]] = {}
        for name, parent in PARENT.items():
            children.setdefault(parent, []).append(name)
        for name in JOINTS:  # parents come first in JOINTS
            parent = PARENT[name]
            offset = pivots[name] - (pivots[parent] if parent else np.zeros(3))
            node = {"name": name}
            if np.any(offset):
                node["translation"] = [float(x) for x in offset]
            self.nodes[name] = self.doc.add("nodes", node)
        for name in JOINTS:
            kids = [self.nodes[c] for c in children.get(name, [])]
            if kids:
                self.doc.json["nodes"][self.nodes[name]]["children"] = kids
        root = self.doc.add("nodes", {"name": "fapplayer", "scale": [METRES_PER_UNIT] * 3,
                                      "children": [self.nodes["base"]]})
        ibm = np.stack([np.eye(4) for _ in JOINTS])
        for k, name in enumerate(JOINTS):
            ibm[k, :3, 3] = -pivots[name]
        # glTF matrices are column-major: the transpose's rows are the columns.
        columns = np.ascontiguousarray(ibm.transpose(0, 2, 1)).reshape(-1, 16).astype(np.float32)
        self.skin = self.doc.add("skins", {
            "name": "fapplayer", "skeleton": self.nodes["base"], "joints": [self.nodes[n] for n in JOINTS],
            "inverseBindMatrices": self.doc.accessor(columns)})
        return root

    def material(self, part: FacePart) -> int:
        """The part's material: its colour or texture, blending, culling; the renderer's finish in extras."""
        from ..render.lighting import ROLE_FINISH, srgb_to_linear
        from ..render.shading import is_textured, part_alpha
        from ..render.surfaces import has_transparency, single_sided

        finish = ROLE_FINISH.get(part.role, ROLE_FINISH["other"])
        textured = is_textured(part)
        alpha = part_alpha(part)
        blend = bool(textured and has_transparency(part.texture)) or alpha < 1.0
        pbr = {"metallicFactor": 0.0, "roughnessFactor": _roughness(finish.shininess)}
        if textured:
            pbr["baseColorFactor"] = [1.0, 1.0, 1.0, alpha]
            mode = "RGBA" if has_transparency(part.texture) else "RGB"
            image = self._image(part.texture, mode)
            pbr["baseColorTexture"] = {"index": self.doc.texture(image)}
        else:
            pbr["baseColorFactor"] = [float(c) for c in srgb_to_linear(np.asarray(part.color, float)[:3])] + [alpha]
        item = {"name": part.name, "pbrMetallicRoughness": pbr,
                "extras": {"role": part.role, "specular": finish.specular, "shininess": finish.shininess,
                           "color": [float(c) for c in np.asarray(part.color, float)[:3]]}}
        if blend:
            item["alphaMode"] = "BLEND"
        if not single_sided(part, blend, part.name in self.inside):
            item["doubleSided"] = True
        return self.doc.add("materials", item)

    def _image(self, image, mode: str) -> int:
        if id(image) not in self.images:
            self.images[id(image)] = self.doc.image(_png(image.convert(mode)))
        return self.images[id(image)]

    def mesh(self, layout) -> int:
        """Mesh and node of one part: skinned, with the targets that move it."""
        rig, doc = self.rig, self.doc
        part = self.face.parts[layout.name]
        split = self.splits[layout.name]
        rows = np.arange(layout.start, layout.stop)[split.vertex_of]
        attributes = {
            "POSITION": doc.accessor(rig.rest[rows].astype(np.float32), target=ARRAY_BUFFER, bounds=True),
            "NORMAL": doc.accessor(part.vertex_normals()[split.vertex_of].astype(np.float32), target=ARRAY_BUFFER),
        }
        if split.uv is not None:
            attributes["TEXCOORD_0"] = doc.accessor(split.uv.astype(np.float32), target=ARRAY_BUFFER)
        joints, weights = skin_influences(rig.skin[rows])
        attributes["JOINTS_0"] = doc.accessor(joints, target=ARRAY_BUFFER)
        attributes["WEIGHTS_0"] = doc.accessor(weights, target=ARRAY_BUFFER, normalized=True)
        faces = split.faces.astype(np.uint16 if len(rows) <= 65535 else np.uint32).ravel()
        primitive = {"attributes": attributes, "indices": doc.accessor(faces, target=ELEMENT_ARRAY_BUFFER),
                     "material": self.material(part), "mode": 4}
        targets, names, which = [], [], []
        block = self.targets[3 * layout.start:3 * layout.stop].tocsc()
        for i in range(block.shape[1]):
            column = block[:, i]
            if column.nnz == 0:
                continue
            d = column.toarray().reshape(-1, 3)[split.vertex_of]
            moved = np.flatnonzero(np.any(d != 0.0, axis=1))
            if not len(moved):
                continue
            targets.append({"POSITION": doc.sparse_accessor(len(rows), moved, d[moved])})
            names.append(self.target_names[i])
            which.append(i)
        mesh = {"name": layout.name, "primitives": [primitive]}
        extras = {}
        if len(split.vertex_of) > len(part.vertices):
            extras["seam_vertices"] = [int(v) for v in split.vertex_of[len(part.vertices):]]
        if targets:
            primitive["targets"] = targets
            mesh["weights"] = [0.0] * len(targets)
            extras["targetNames"] = names
        if extras:
            mesh["extras"] = extras
        self.mesh_targets[layout.name] = which
        node = doc.add("nodes", {"name": layout.name, "mesh": doc.add("meshes", mesh), "skin": self.skin})
        self.mesh_nodes[layout.name] = node
        return node

    def cameras(self) -> list[int]:
        """One camera node per view of the renderer, framed as play frames it at 4:3."""
        from ..render.camera import FIELD_OF_VIEW, VIEWS, frame_points
        from ..render.renderer import framing_points

        nodes = []
        points = framing_points(self.face)
        for view in VIEWS:
            pose, distance = frame_points(points, view, CAMERA_ASPECT)
            camera = self.doc.add("cameras", {"name": view, "type": "perspective", "perspective": {
                "yfov": FIELD_OF_VIEW, "aspectRatio": CAMERA_ASPECT,
                "znear": distance * 0.05 * METRES_PER_UNIT, "zfar": distance * 20 * METRES_PER_UNIT}})
            nodes.append(self.doc.add("nodes", {
                "name": f"camera {view}", "camera": camera,
                "translation": [float(x) * METRES_PER_UNIT for x in pose[:3, 3]],
                "rotation": [float(x) for x in quaternion(pose[:3, :3])]}))
        return nodes

    # ---------------------------------------------------------------- animation
    def animation(self, fits: list[FrameFit], end: float, name: str) -> None:
        """The frames as STEP keys (a last key at `end` holds the last frame), targets weighted per mesh."""
        doc = self.doc
        times = np.array([f.time for f in fits] + ([end] if end > fits[-1].time else []))
        keys = key_times(times)
        rows = list(range(len(fits))) + ([len(fits) - 1] if len(times) > len(fits) else [])
        t_input = doc.accessor(keys, bounds=True)
        samplers, channels = [], []

        def channel(node: int, path: str, values: np.ndarray) -> None:
            samplers.append({"input": t_input, "output": doc.accessor(np.ascontiguousarray(values, np.float32)),
                             "interpolation": "STEP"})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": node, "path": path}})

        world = {}
        for k, joint in enumerate(JOINTS):
            world[joint] = [f.joints[k] for f in fits]
        for k, joint in enumerate(JOINTS):
            parent = PARENT[joint]
            rest = self.rig.pivots[joint] - (self.rig.pivots[parent] if parent else np.zeros(3))
            translations, rotations = [], []
            for f in rows:
                # The node's world transform is (motion) x (rest placement); local = parent^-1 x own.
                own = world[joint][f].copy()
                own[:3, 3] += own[:3, :3] @ self.rig.pivots[joint]
                if parent:
                    up = world[parent][f].copy()
                    up[:3, 3] += up[:3, :3] @ self.rig.pivots[parent]
                    local = invert(up) @ own
                else:
                    local = own
                translations.append(local[:3, 3])
                rotations.append(quaternion(local[:3, :3]))
            translations, rotations = np.array(translations), np.array(rotations)
            if np.abs(translations - rest).max() > 1e-9:
                channel(self.nodes[joint], "translation", translations)
            if np.abs(rotations - [0, 0, 0, 1]).max() > 1e-9:
                channel(self.nodes[joint], "rotation", rotations)
        weights = np.array([fits[f].weights for f in rows])
        for part, which in self.mesh_targets.items():
            if which:
                channel(self.mesh_nodes[part], "weights", weights[:, which].reshape(-1))
        doc.add("animations", {"name": name, "samplers": samplers, "channels": channels})

    def split_signs(self, fits: list[FrameFit]) -> list[FrameFit]:
        """For Blender, which clamps negative shape-key weights to 0: every target whose weights
        take both signs becomes two, each scaled so that its weights stay in 0..1."""
        import scipy.sparse as sp

        weights = np.array([f.weights for f in fits])
        columns, entries, names, values, out = [], [], [], [], []
        for i, entry in enumerate(self.entries):
            w = weights[:, i]
            hi, lo = float(max(w.max(), 0.0)), float(max(-w.min(), 0.0))
            for sign, peak in ((1.0, hi), (-1.0, lo)):
                if peak == 0.0 and (sign < 0 or lo > 0):
                    continue  # a sign the stream never takes (a target never used keeps its + half)
                scale = sign * (peak if peak > 0 else 1.0)
                columns.append(self.targets[:, i] * scale)
                entries.append(entry)
                names.append(self._target_name(entry, "" if lo == 0.0 else (" (+)" if sign > 0 else " (-)")))
                values.append(self.values[i] * scale)
                out.append(np.clip(w / scale, 0.0, 1.0))
        self.targets = sp.hstack(columns, format="csc")
        self.entries, self.target_names, self.values = entries, names, np.array(values)
        w = np.column_stack(out)
        return [FrameFit(f.joints, w[k], f.time) for k, f in enumerate(fits)]
