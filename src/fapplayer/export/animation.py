"""`fapplayer export`: a face and a FAP stream as a glTF 2.0 animation (.glb), or the rigged face alone.

The pipeline: `Animator` -> `LinearRig` (linear.py: joints, skin weights, morph basis, read
back from the Animator's poses) -> each frame of the stream fitted to it -> `DocumentBuilder`
(document.py) -> one .glb written atomically (and the audio copied beside it).
"""
from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from typing import TYPE_CHECKING

from ..errors import FapplayerError, OutputError
from ..files import same_file
from ..stopping import raise_if_stopped
from .document import METRES_PER_UNIT, DocumentBuilder
from .linear import JOINTS, NECK_JOINT_SHARE, FrameFit, LinearRig, build_linear_rig
from .residual import StreamFit, close_stream

if TYPE_CHECKING:
    from ..animate import Animator
    from ..face import FaceModel
    from ..stream import FapStream


@dataclass
class ExportResult:
    """What an export wrote."""

    output: Path
    bytes: int
    frames: int  # stream frames animated (0 for the face alone)
    targets: int  # morph targets in the file
    audio: Path | None = None  # the audio beside the .glb
    warnings: list[str] = field(default_factory=list)
    residual: int = 0  # of the targets, the stream's own residual ones (residual.py)


def audio_beside(output: str | os.PathLike, audio: str | os.PathLike) -> Path:
    """Where the audio of `output` goes: the audio itself when it is already in the output's folder,
    else a copy named after the output (anim.glb -> anim.wav)."""
    out, src = Path(output), Path(audio)
    if same_file(src.parent, out.parent or Path(".")):
        return src
    return out.with_suffix(src.suffix.lower() or ".wav")


def audio_copy(output: str | os.PathLike, audio: str | os.PathLike) -> Path | None:
    """The copy of `audio` that an export to `output` writes beside it, or None when the audio is already there."""
    place = audio_beside(output, audio)
    return None if place == Path(audio) else place


def rig_for(face: FaceModel | None = None, animator: Animator | None = None) -> LinearRig:
    """The LinearRig of `animator`, or of a new Animator of `face` (default: the built-in head)."""
    from ..animate import Animator
    from ..heads import default_face

    if animator is None:
        animator = Animator(face if face is not None else default_face())
    return build_linear_rig(animator)


def fit_stream(rig: LinearRig, stream: FapStream) -> StreamFit:
    """Every frame of `stream` fitted to the rig, with the stream's own residual targets where the
    rig's basis misses a frame by more than the bound (residual.py); stops between frames when a
    stop signal came."""
    def checked():
        for pair in rig.fits_and_misses(stream):
            raise_if_stopped()
            yield pair

    return close_stream(rig, checked())


def glb_bytes(rig: LinearRig, stream: FapStream | None = None, fits: Sequence[FrameFit] | None = None, *,
              blender: bool = False, audio: dict | None = None) -> bytes:
    """The .glb of a rig, animated by a stream's `fits` when given (see document.py); fits from
    `fit_stream` bring the rig they were made on (`rig` with the stream's targets)."""
    return _glb(rig, stream, fits, blender=blender, audio=audio)[0]


def _glb(rig: LinearRig, stream: FapStream | None, fits: Sequence[FrameFit] | None, *, blender: bool,
         audio: dict | None) -> tuple[bytes, dict]:
    """glb_bytes, and the file's extras.fapplayer (what it holds, for the caller's summary)."""
    if isinstance(fits, StreamFit):
        if fits.rig is not rig and fits.rig.animator is not rig.animator:
            raise ValueError("the fits were made on another face's rig than the one given")
        rig = fits.rig
    builder = DocumentBuilder(rig)
    if fits is not None and blender:
        fits = builder.split_signs(fits)
    root = builder.skeleton()
    meshes = [builder.mesh(layout) for layout in rig.parts]
    cameras = builder.cameras()
    doc = builder.doc
    doc.add("scenes", {"name": rig.animator.face.name, "nodes": [root, *meshes, *cameras]})
    doc.json["scene"] = 0
    extras = describe(builder, stream)
    if fits is not None:
        builder.animation(fits, float(stream.duration), stream.name or "stream")
    if audio is not None:
        extras["audio"] = audio
    doc.json["extras"] = {"fapplayer": extras}
    return doc.glb(), extras


def describe(builder: DocumentBuilder, stream: FapStream | None = None) -> dict:
    """The file's `extras.fapplayer`: units, targets, joints, the renderer's look, the stream's timing."""
    from ..version import __version__
    from ..mpeg4 import FAPS
    from ..render.camera import three_point_lights
    from ..render.lighting import AMBIENT_GROUND, AMBIENT_SKY, GAMMA, WRAP
    from ..options import DEFAULT_BACKGROUND

    rig = builder.rig
    animator = rig.animator
    face = animator.face
    targets = [{"name": name, "fap": t.fap or None, "side": t.side, "kind": t.kind, "value": float(value)}
               for name, t, value in zip(builder.target_names, builder.entries, builder.values)]
    joints = {
        "head": {"faps": [48, 49, 50], "pivot": rig.pivots["head"].tolist(),
                 "turn": "R = yaw(FAP 49) pitch(FAP 48) roll(FAP 50) about the axes of each FAP"},
        "neck": {"faps": [48, 49, 50], "pivot": rig.pivots["neck"].tolist(), "share": NECK_JOINT_SHARE},
        "jaw": {"faps": [3, 14, 15], "pivot": rig.pivots["jaw"].tolist(),
                "axis": None if animator.hinge is None else np.asarray(animator.hinge.axis, float).tolist()},
        "l_eye": {"faps": [23, 25, 27], "pivot": rig.pivots["l_eye"].tolist()},
        "r_eye": {"faps": [24, 26, 28], "pivot": rig.pivots["r_eye"].tolist()},
    }
    lights = [{"name": name, "direction": [float(x) for x in direction], "intensity": float(intensity)}
              for name, direction, intensity in three_point_lights(np.eye(4))]
    out = {
        "generator": f"fapplayer {__version__}",
        "face": face.name,
        "units": "cm (the skeleton's root node 'fapplayer' scales them to metres)",
        "metres_per_unit": METRES_PER_UNIT,
        "fapu": {k: float(v) for k, v in face.fapu.as_dict().items()},
        "targets": targets,
        "target_weights": "weight 1 is the target's FAP at 'value'; a 'side' target takes values of "
                          "that sign only; a corrective adds what its FAP's primary target misses "
                          "from the primary's value to its own; a residual target (no FAP) is the "
                          "stream's own, what the FAP targets miss in some of its frames, weighted by "
                          "the animation alone",
        "joints": joints,
        "joint_order": list(JOINTS),
        "fap_names": {str(f.number): f.name for f in FAPS},
        "look": {"lights": lights, "lights_frame": "camera axes (x right, y up, z towards the viewer)",
                 "ambient_sky": AMBIENT_SKY, "ambient_ground": AMBIENT_GROUND, "wrap": WRAP, "gamma": GAMMA,
                 "background": list(DEFAULT_BACKGROUND)},
    }
    if stream is not None:
        numbers = stream.frame_numbers
        out["stream"] = {"name": stream.name, "source": os.path.basename(stream.source) if stream.source else None,
                         "fps": float(stream.fps), "frames": int(stream.n_frames),
                         "frame_numbers": [int(numbers[0]), int(numbers[-1])] if len(numbers) else [],
                         "duration": float(stream.duration),
                         "timing": "frame k of the stream at (frame number - first) / fps seconds, STEP keys"}
    return out


def export_animation(stream: FapStream | str | os.PathLike, output: str | os.PathLike, *,
                     face: FaceModel | None = None, animator: Animator | None = None,
                     audio: str | os.PathLike | None = None, blender: bool = False,
                     rig: LinearRig | None = None) -> ExportResult:
    """Write `stream` (a FapStream or a .fap path) on a face as an animated .glb (what `fapplayer export` does)."""
    from ..files import atomic_path, check_outputs, one_commit
    from ..stream import as_stream

    source = stream if isinstance(stream, (str, os.PathLike)) else getattr(stream, "source", None)
    out = Path(output)
    placed = audio_beside(out, audio) if audio is not None else None  # where the file's sound is
    copy = audio_copy(out, audio) if audio is not None else None
    check_outputs({"-o": out, "the audio copy": copy},
                  {"STREAM": source, "--audio": audio, **_face_files(face, animator, rig)})
    stream = as_stream(stream)
    if stream.n_frames == 0:
        raise FapplayerError("the stream has no frames", source)
    warnings: list[str] = []
    audio_extras = None
    if audio is not None:
        from ..output.video import audio_duration

        seconds = audio_duration(audio)
        if abs(seconds - float(stream.duration)) > 1.0 / float(stream.fps):
            warnings.append(f"the audio lasts {seconds:.2f} s and the stream {float(stream.duration):.2f} s: "
                            "both start at 0, a player goes on with what is longer")
        audio_extras = {"uri": placed.name, "offset": 0.0, "duration": float(seconds)}
    rig = rig or rig_for(face, animator)
    rig.animator.clear_warnings()  # this stream's warnings only
    fits = fit_stream(rig, stream)
    data, extras = _glb(rig, stream, fits, blender=blender, audio=audio_extras)
    face_warnings = list(rig.animator.face.warnings)
    warnings = list(stream.warnings) + face_warnings + rig.warnings + [
        w for w in rig.animator.warnings if w not in face_warnings] + warnings
    if copy is not None:
        with one_commit(), atomic_path(copy) as tmp_audio, atomic_path(out) as tmp:  # the file and its sound, or neither
            shutil.copyfile(audio, tmp_audio)
            tmp.write_bytes(data)
    else:
        with atomic_path(out) as tmp:
            tmp.write_bytes(data)
    targets = extras["targets"]
    return ExportResult(out, len(data), len(fits), len(targets), placed, warnings,
                        sum(t["kind"] == "residual" for t in targets))


def _face_files(face: FaceModel | None, animator: Animator | None, rig: LinearRig | None) -> dict[str, object]:
    """The files the face to export was read from (none for the built-in head): no output writes over them."""
    given = rig.animator.face if rig is not None else animator.face if animator is not None else face
    return given.input_files() if given is not None else {}


def export_face(output: str | os.PathLike, *, face: FaceModel | None = None, animator: Animator | None = None,
                rig: LinearRig | None = None) -> ExportResult:
    """Write the rigged face alone, its FAP morph basis at rest and no animation (`fapplayer export --face-only`)."""
    from ..files import atomic_path, check_outputs

    out = Path(output)
    check_outputs({"-o": out}, _face_files(face, animator, rig))
    rig = rig or rig_for(face, animator)
    data, extras = _glb(rig, None, None, blender=False, audio=None)
    with atomic_path(out) as tmp:
        tmp.write_bytes(data)
    return ExportResult(out, len(data), 0, len(extras["targets"]), None,
                        list(rig.animator.face.warnings) + list(rig.warnings) + list(rig.animator.warnings))


__all__ = ["ExportResult", "OutputError", "StreamFit", "audio_beside", "audio_copy", "export_animation", "export_face", "fit_stream",
           "glb_bytes", "rig_for"]
