"""Moved in 0.2.0 to `fapplayer.heads.ict`; kept for scripts written against 0.1 (ICT's fidelity
tool among them); removed in 0.3.0. The layer test allows this one upward import (COMPAT)."""
from ..heads.ict.mesh import ict_number, ict_part_vertex, ict_vertices

__all__ = ["ict_number", "ict_part_vertex", "ict_vertices"]
