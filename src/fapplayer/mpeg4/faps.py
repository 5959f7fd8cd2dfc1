"""The 68 facial animation parameters (FAPs) of MPEG-4 (ISO/IEC 14496-2, Annex C, table C-1).

Face frame: x to the face's own left (the viewer's right), y up, z forward (the face looks
along +z). "left" and "right" in the standard are always the face's own sides.

- Translations carry the unit vector along which a positive value moves the feature point.
- Rotations (value in AU = 1e-5 rad) carry the axis about which a positive value turns the
  part right-handedly (counter-clockwise looking down the axis towards the origin).
- Pupil dilation (29, 30) is neither: the pupil grows about its centre, so its kind is
  "scale" and it has no direction.
- FAP 1 (viseme) and FAP 2 (expression) are high level: no unit, no direction, no point.
"""
from __future__ import annotations

from dataclasses import dataclass

#: Kinds of FAP. "scale" is pupil dilation only.
KINDS = ("highlevel", "translation", "rotation", "scale")

#: The standard's "positive motion" words for translations, as face-frame unit vectors.
_MOTION = {
    "up": (0.0, 1.0, 0.0),
    "down": (0.0, -1.0, 0.0),
    "left": (1.0, 0.0, 0.0),
    "right": (-1.0, 0.0, 0.0),
    "forward": (0.0, 0.0, 1.0),
}

# Rotation axes. Each is chosen so that the standard's positive motion is a right-handed turn:
# - pitch "down": +x; turning +z (forward) about +x goes to -y, so the gaze / face tips down
#   (head_pitch > 0 bows the head).
# - yaw "left": +y; turning +z about +y goes to +x, the face's left (the face turns to its left).
# - roll "right": +z; turning +y about +z goes to -x, so the top of the head tips towards the
#   face's right shoulder.
# - tongue roll "concave upward": the left border (6.3, at +x) curls up, i.e. turns about +z
#   (+x goes to +y); the right border (6.4) mirrors it about -z. The axis given is the left one.
_AXIS = {
    "pitch": (1.0, 0.0, 0.0),
    "yaw": (0.0, 1.0, 0.0),
    "roll": (0.0, 0.0, 1.0),
}


@dataclass(frozen=True)
class FapInfo:
    """One row of the FAP table."""

    number: int
    name: str
    description: str
    fapu: str | None  # "MNS", "MW", "ES", "ENS", "IRISD", "AU"; None for FAP 1 and 2
    bidirectional: bool | None  # None for FAP 1 and 2
    kind: str  # one of KINDS
    direction: tuple[float, float, float] | None  # motion vector or rotation axis, see module doc
    positive_motion: str | None  # the standard's own words ("down", "concave upward", ...)
    feature_point: str | None  # the point the FAP moves; None for FAP 1 and 2
    feature_points: tuple[str, ...]  # every point it moves (tongue_roll moves 6.3 and 6.4)
    group: int
    quant_step: int
    range: tuple[int, int]  # the standard's min/max I-frame *quantized* value

    @property
    def value_range(self) -> tuple[int, int]:
        """Min/max of the FAP value itself (FAPU/AU): quantized range times quantiser step."""
        return (self.range[0] * self.quant_step, self.range[1] * self.quant_step)


def _fap(number, name, fapu, uni_bi, motion, group, points, step, lo, hi, description, axis=None):
    points = tuple(points.split()) if points else ()
    if fapu is None:
        kind, direction = "highlevel", None
    elif axis is not None:
        kind, direction = "rotation", _AXIS[axis]
    elif motion == "growing":
        kind, direction = "scale", None
    else:
        kind, direction = "translation", _MOTION[motion]
    return FapInfo(
        number=number, name=name, description=description, fapu=fapu,
        bidirectional=None if uni_bi is None else uni_bi == "B", kind=kind, direction=direction,
        positive_motion=motion, feature_point=points[0] if points else None,
        feature_points=points, group=group, quant_step=step, range=(lo, hi),
    )


# number, name, FAPU, U/B, positive motion, group, feature point(s), quantiser step,
# I-frame quantized min, max, description.
FAPS: tuple[FapInfo, ...] = (
    # High level. Their sub-fields are in mpeg4.highlevel; the 0..63 range is that of the blend
    # and intensity fields.
    _fap(1, "viseme", None, None, None, 1, "", 1, 0, 63,
         "Blend of two visemes (viseme_select1, viseme_select2, viseme_blend, viseme_def)"),
    _fap(2, "expression", None, None, None, 1, "", 1, 0, 63,
         "Blend of two expressions (expression_select1, expression_intensity1, expression_select2, "
         "expression_intensity2, init_face, expression_def)"),
    # Group 2: jaw, chin, inner lips.
    _fap(3, "open_jaw", "MNS", "U", "down", 2, "2.1", 4, 0, 1080,
         "Vertical jaw displacement (does not affect mouth opening)"),
    _fap(4, "lower_t_midlip", "MNS", "B", "down", 2, "2.2", 2, -600, 600,
         "Vertical top middle inner lip displacement"),
    _fap(5, "raise_b_midlip", "MNS", "B", "up", 2, "2.3", 2, -1860, 1860,
         "Vertical bottom middle inner lip displacement"),
    _fap(6, "stretch_l_cornerlip", "MW", "B", "left", 2, "2.4", 2, -600, 600,
         "Horizontal displacement of left inner lip corner"),
    _fap(7, "stretch_r_cornerlip", "MW", "B", "right", 2, "2.5", 2, -600, 600,
         "Horizontal displacement of right inner lip corner"),
    _fap(8, "lower_t_lip_lm", "MNS", "B", "down", 2, "2.6", 2, -600, 600,
         "Vertical displacement of midpoint between left corner and middle of top inner lip"),
    _fap(9, "lower_t_lip_rm", "MNS", "B", "down", 2, "2.7", 2, -600, 600,
         "Vertical displacement of midpoint between right corner and middle of top inner lip"),
    _fap(10, "raise_b_lip_lm", "MNS", "B", "up", 2, "2.8", 2, -1860, 1860,
         "Vertical displacement of midpoint between left corner and middle of bottom inner lip"),
    _fap(11, "raise_b_lip_rm", "MNS", "B", "up", 2, "2.9", 2, -1860, 1860,
         "Vertical displacement of midpoint between right corner and middle of bottom inner lip"),
    _fap(12, "raise_l_cornerlip", "MNS", "B", "up", 2, "2.4", 2, -600, 600,
         "Vertical displacement of left inner lip corner"),
    _fap(13, "raise_r_cornerlip", "MNS", "B", "up", 2, "2.5", 2, -600, 600,
         "Vertical displacement of right inner lip corner"),
    _fap(14, "thrust_jaw", "MNS", "U", "forward", 2, "2.1", 1, 0, 600,
         "Depth displacement of jaw"),
    _fap(15, "shift_jaw", "MW", "B", "right", 2, "2.1", 1, -1080, 1080,
         "Side to side displacement of jaw"),
    _fap(16, "push_b_lip", "MNS", "B", "forward", 2, "2.3", 1, -1080, 1080,
         "Depth displacement of bottom middle lip"),
    _fap(17, "push_t_lip", "MNS", "B", "forward", 2, "2.2", 1, -1080, 1080,
         "Depth displacement of top middle lip"),
    _fap(18, "depress_chin", "MNS", "B", "up", 2, "2.10", 1, -420, 420,
         "Upward and compressing movement of the chin (like in sadness)"),
    # Group 3: eyelids, eyeballs, pupils.
    # 19/20: straight down, as the standard says. Xface 1.0 uses (0, -1, 0.5) so the lid slides
    # over the eyeball; following the eyeball surface is the animator's business, not the table's.
    # 19: IRISD, as for 20-22; Xface scales FAP 19 by MNS only through an off-by-one index range.
    _fap(19, "close_t_l_eyelid", "IRISD", "B", "down", 3, "3.1", 1, -1080, 1080,
         "Vertical displacement of top left eyelid"),
    _fap(20, "close_t_r_eyelid", "IRISD", "B", "down", 3, "3.2", 1, -1080, 1080,
         "Vertical displacement of top right eyelid"),
    _fap(21, "close_b_l_eyelid", "IRISD", "B", "up", 3, "3.3", 1, -600, 600,
         "Vertical displacement of bottom left eyelid"),
    _fap(22, "close_b_r_eyelid", "IRISD", "B", "up", 3, "3.4", 1, -600, 600,
         "Vertical displacement of bottom right eyelid"),
    # 23-26 rotate the eyeball about its centre; the FDP point is the pupil 3.5 / 3.6. The range
    # is the quantized one (+-1200 / +-900); Greta's +-153600 / +-115200 is that times the step
    # 128, which is `value_range` here.
    _fap(23, "yaw_l_eyeball", "AU", "B", "left", 3, "3.5", 128, -1200, 1200,
         "Horizontal orientation of left eyeball", axis="yaw"),
    _fap(24, "yaw_r_eyeball", "AU", "B", "left", 3, "3.6", 128, -1200, 1200,
         "Horizontal orientation of right eyeball", axis="yaw"),
    _fap(25, "pitch_l_eyeball", "AU", "B", "down", 3, "3.5", 128, -900, 900,
         "Vertical orientation of left eyeball", axis="pitch"),
    _fap(26, "pitch_r_eyeball", "AU", "B", "down", 3, "3.6", 128, -900, 900,
         "Vertical orientation of right eyeball", axis="pitch"),
    _fap(27, "thrust_l_eyeball", "ES", "B", "forward", 3, "3.5", 1, -600, 600,
         "Depth displacement of left eyeball"),
    _fap(28, "thrust_r_eyeball", "ES", "B", "forward", 3, "3.6", 1, -600, 600,
         "Depth displacement of right eyeball"),
    # 29/30: the range is unverified in the sources (Greta's editor lacks these FAPs).
    _fap(29, "dilate_l_pupil", "IRISD", "B", "growing", 3, "3.5", 1, -420, 420,
         "Dilation of left pupil"),
    _fap(30, "dilate_r_pupil", "IRISD", "B", "growing", 3, "3.6", 1, -420, 420,
         "Dilation of right pupil"),
    # Group 4: eyebrows. Squeezing moves each eyebrow towards the middle of the face.
    _fap(31, "raise_l_i_eyebrow", "ENS", "B", "up", 4, "4.1", 2, -900, 900,
         "Vertical displacement of left inner eyebrow"),
    _fap(32, "raise_r_i_eyebrow", "ENS", "B", "up", 4, "4.2", 2, -900, 900,
         "Vertical displacement of right inner eyebrow"),
    _fap(33, "raise_l_m_eyebrow", "ENS", "B", "up", 4, "4.3", 2, -900, 900,
         "Vertical displacement of left middle eyebrow"),
    _fap(34, "raise_r_m_eyebrow", "ENS", "B", "up", 4, "4.4", 2, -900, 900,
         "Vertical displacement of right middle eyebrow"),
    _fap(35, "raise_l_o_eyebrow", "ENS", "B", "up", 4, "4.5", 2, -900, 900,
         "Vertical displacement of left outer eyebrow"),
    _fap(36, "raise_r_o_eyebrow", "ENS", "B", "up", 4, "4.6", 2, -900, 900,
         "Vertical displacement of right outer eyebrow"),
    _fap(37, "squeeze_l_eyebrow", "ES", "B", "right", 4, "4.1", 1, -900, 900,
         "Horizontal displacement of left eyebrow"),
    _fap(38, "squeeze_r_eyebrow", "ES", "B", "left", 4, "4.2", 1, -900, 900,
         "Horizontal displacement of right eyebrow"),
    # Group 5: cheeks. 41/42 are uni-directional as in the standard's table (and vAcademia);
    # Greta's editor offers -900..900. The reader warns on negative values, it does not reject.
    _fap(39, "puff_l_cheek", "ES", "B", "left", 5, "5.1", 2, -900, 900,
         "Horizontal displacement of left cheek"),
    _fap(40, "puff_r_cheek", "ES", "B", "right", 5, "5.2", 2, -900, 900,
         "Horizontal displacement of right cheek"),
    _fap(41, "lift_l_cheek", "ENS", "U", "up", 5, "5.3", 2, -900, 900,
         "Vertical displacement of left cheek"),
    _fap(42, "lift_r_cheek", "ENS", "U", "up", 5, "5.4", 2, -900, 900,
         "Vertical displacement of right cheek"),
    # Group 6: tongue. 45 (thrust) is in MW as the standard has it, unlike 44/46 (MNS).
    _fap(43, "shift_tongue_tip", "MW", "B", "right", 6, "6.1", 1, -1080, 1080,
         "Horizontal displacement of tongue tip"),
    _fap(44, "raise_tongue_tip", "MNS", "B", "up", 6, "6.1", 1, -1080, 1080,
         "Vertical displacement of tongue tip"),
    _fap(45, "thrust_tongue_tip", "MW", "B", "forward", 6, "6.1", 1, -1080, 1080,
         "Depth displacement of tongue tip"),
    _fap(46, "raise_tongue", "MNS", "B", "up", 6, "6.2", 1, -1080, 1080,
         "Vertical displacement of tongue"),
    # 47: uni-directional, 0..300 as in the standard's table; Greta's editor's -300..300 "up"
    # would let the tongue roll into a cap shape, which the standard does not describe.
    _fap(47, "tongue_roll", "AU", "U", "concave upward", 6, "6.3 6.4", 512, 0, 300,
         "Rolling of the tongue into U shape", axis="roll"),
    # Group 7: head rotation about the top of the spine (7.1).
    _fap(48, "head_pitch", "AU", "B", "down", 7, "7.1", 170, -1860, 1860,
         "Head pitch angle from top of spine", axis="pitch"),
    _fap(49, "head_yaw", "AU", "B", "left", 7, "7.1", 170, -1860, 1860,
         "Head yaw angle from top of spine", axis="yaw"),
    _fap(50, "head_roll", "AU", "B", "right", 7, "7.1", 170, -1860, 1860,
         "Head roll angle from top of spine", axis="roll"),
    # Group 8: outer lips.
    _fap(51, "lower_t_midlip_o", "MNS", "B", "down", 8, "8.1", 2, -600, 600,
         "Vertical top middle outer lip displacement"),
    _fap(52, "raise_b_midlip_o", "MNS", "B", "up", 8, "8.2", 2, -1860, 1860,
         "Vertical bottom middle outer lip displacement"),
    _fap(53, "stretch_l_cornerlip_o", "MW", "B", "left", 8, "8.3", 2, -600, 600,
         "Horizontal displacement of left outer lip corner"),
    _fap(54, "stretch_r_cornerlip_o", "MW", "B", "right", 8, "8.4", 2, -600, 600,
         "Horizontal displacement of right outer lip corner"),
    _fap(55, "lower_t_lip_lm_o", "MNS", "B", "down", 8, "8.5", 2, -600, 600,
         "Vertical displacement of midpoint between left corner and middle of top outer lip"),
    _fap(56, "lower_t_lip_rm_o", "MNS", "B", "down", 8, "8.6", 2, -600, 600,
         "Vertical displacement of midpoint between right corner and middle of top outer lip"),
    _fap(57, "raise_b_lip_lm_o", "MNS", "B", "up", 8, "8.7", 2, -1860, 1860,
         "Vertical displacement of midpoint between left corner and middle of bottom outer lip"),
    _fap(58, "raise_b_lip_rm_o", "MNS", "B", "up", 8, "8.8", 2, -1860, 1860,
         "Vertical displacement of midpoint between right corner and middle of bottom outer lip"),
    _fap(59, "raise_l_cornerlip_o", "MNS", "B", "up", 8, "8.3", 2, -600, 600,
         "Vertical displacement of left outer lip corner"),
    _fap(60, "raise_r_cornerlip_o", "MNS", "B", "up", 8, "8.4", 2, -600, 600,
         "Vertical displacement of right outer lip corner"),
    # Group 9: nose.
    _fap(61, "stretch_l_nose", "ENS", "B", "left", 9, "9.1", 1, -540, 540,
         "Horizontal displacement of left side of nose"),
    _fap(62, "stretch_r_nose", "ENS", "B", "right", 9, "9.2", 1, -540, 540,
         "Horizontal displacement of right side of nose"),
    _fap(63, "raise_nose", "ENS", "B", "up", 9, "9.3", 1, -680, 680,
         "Vertical displacement of nose tip"),
    _fap(64, "bend_nose", "ENS", "B", "right", 9, "9.3", 1, -900, 900,
         "Horizontal displacement of nose tip"),
    # Group 10: ears. 67/68 pull the back of the ear (10.3 / 10.4); Greta's editor labels them
    # 10.1 / 10.2, a copy of the labels of 65/66.
    _fap(65, "raise_l_ear", "ENS", "B", "up", 10, "10.1", 1, -900, 900,
         "Vertical displacement of left ear"),
    _fap(66, "raise_r_ear", "ENS", "B", "up", 10, "10.2", 1, -900, 900,
         "Vertical displacement of right ear"),
    _fap(67, "pull_l_ear", "ENS", "B", "left", 10, "10.3", 1, -900, 900,
         "Horizontal displacement of left ear"),
    _fap(68, "pull_r_ear", "ENS", "B", "right", 10, "10.4", 1, -900, 900,
         "Horizontal displacement of right ear"),
)

#: The number of FAPs (FAP 1 and 2 high level, 3-68 low level); column k-1 of a frame is FAP k.
N_FAPS = len(FAPS)

#: The ten FAP groups: number -> (first FAP, last FAP, content).
FAP_GROUPS: dict[int, tuple[int, int, str]] = {
    1: (1, 2, "visemes and expressions"),
    2: (3, 18, "jaw, chin, inner lower/upper lip, lip corners, midlip"),
    3: (19, 30, "eyelids, eyeballs, pupils"),
    4: (31, 38, "eyebrows"),
    5: (39, 42, "cheeks"),
    6: (43, 47, "tongue"),
    7: (48, 50, "head rotation"),
    8: (51, 60, "outer lip"),
    9: (61, 64, "nose"),
    10: (65, 68, "ears"),
}

_BY_NAME = {f.name: f for f in FAPS}


def fap_info(number_or_name: int | str) -> FapInfo:
    """The table row of a FAP given its number (1..68) or its name ("open_jaw")."""
    if isinstance(number_or_name, str):
        try:
            return _BY_NAME[number_or_name]
        except KeyError:
            raise KeyError(f"no FAP is named {number_or_name!r}") from None
    number = int(number_or_name)
    if not 1 <= number <= len(FAPS):
        raise KeyError(f"FAP numbers are 1..{len(FAPS)}, not {number}")
    return FAPS[number - 1]


def fap_values(values: dict[int, float]):
    """One frame's FAP values, a (68,) numpy array, from {FAP number: value}; the rest 0."""
    import numpy as np

    out = np.zeros(N_FAPS)
    for number, value in values.items():
        out[fap_info(int(number)).number - 1] = value
    return out


def head_rotation(pitch: float, yaw: float, roll: float):
    """The head's turn for FAPs 48-50 (head_pitch, head_yaw, head_roll, in AU): R = yaw . pitch . roll,
    each about its FAP's axis, a (3, 3) matrix."""
    import numpy as np

    from ..geometry import rotation
    from .fapu import AU

    return (rotation(FAPS[48].direction, yaw * AU) @ rotation(FAPS[47].direction, pitch * AU)
            @ rotation(FAPS[49].direction, roll * AU)) if (pitch or yaw or roll) else np.eye(3)


def head_rotations(pitch, yaw, roll):
    """`head_rotation` of every frame: arrays (F,) of AU -> (F, 3, 3)."""
    from ..geometry import rotations
    from .fapu import AU

    return (rotations(FAPS[48].direction, yaw * AU) @ rotations(FAPS[47].direction, pitch * AU)
            @ rotations(FAPS[49].direction, roll * AU))

