"""FAP numbers by the standard's names, for the animation code to index values with.

The numbers come from the FAP table (`fapplayer.mpeg4.FAPS`, the one source); this module only
names the ones the animation reads, so that code says `v[OPEN_JAW - 1]` instead of `v[2]`. A
frame's values are an array of 68, FAP k at index k - 1.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..mpeg4.faps import fap_info


def fap_number(name: str) -> int:
    """The number of the FAP the standard calls `name` (e.g. "open_jaw" -> 3)."""
    return fap_info(name).number


VISEME, EXPRESSION = fap_number("viseme"), fap_number("expression")
OPEN_JAW, THRUST_JAW, SHIFT_JAW = fap_number("open_jaw"), fap_number("thrust_jaw"), fap_number("shift_jaw")
JAW_FAPS = (OPEN_JAW, THRUST_JAW, SHIFT_JAW)
LOWER_T_MIDLIP, RAISE_B_MIDLIP = fap_number("lower_t_midlip"), fap_number("raise_b_midlip")
PUSH_B_LIP, PUSH_T_LIP = fap_number("push_b_lip"), fap_number("push_t_lip")
#: The FAPs that move a lip corner (inner and outer contour), which slide it along the skin.
CORNER_FAPS = tuple(fap_number(n) for n in (
    "stretch_l_cornerlip", "stretch_r_cornerlip", "raise_l_cornerlip", "raise_r_cornerlip",
    "stretch_l_cornerlip_o", "stretch_r_cornerlip_o", "raise_l_cornerlip_o", "raise_r_cornerlip_o"))
CLOSE_T_L_EYELID, CLOSE_T_R_EYELID = fap_number("close_t_l_eyelid"), fap_number("close_t_r_eyelid")
CLOSE_B_L_EYELID, CLOSE_B_R_EYELID = fap_number("close_b_l_eyelid"), fap_number("close_b_r_eyelid")
SHIFT_TONGUE_TIP, RAISE_TONGUE_TIP = fap_number("shift_tongue_tip"), fap_number("raise_tongue_tip")
THRUST_TONGUE_TIP, RAISE_TONGUE = fap_number("thrust_tongue_tip"), fap_number("raise_tongue")
TONGUE_ROLL = fap_number("tongue_roll")
TONGUE_FAPS = (SHIFT_TONGUE_TIP, RAISE_TONGUE_TIP, THRUST_TONGUE_TIP, RAISE_TONGUE, TONGUE_ROLL)
HEAD_PITCH, HEAD_YAW, HEAD_ROLL = fap_number("head_pitch"), fap_number("head_yaw"), fap_number("head_roll")


@dataclass(frozen=True)
class EyeFaps:
    """The FAPs of one eyeball: its yaw, pitch, thrust and pupil dilation."""

    yaw: int
    pitch: int
    thrust: int
    dilate: int


#: Per side ("l", "r": the face's own left and right).
EYE_FAPS = {side: EyeFaps(*(fap_number(f"{what}_{side}_{organ}") for what, organ in (
    ("yaw", "eyeball"), ("pitch", "eyeball"), ("thrust", "eyeball"), ("dilate", "pupil")))) for side in "lr"}
