"""The symmetric test head: small, procedural, mirror-symmetric to the last bit (head.py builds it)."""
from .head import mirror_vertex_index, symmetric_head

__all__ = ["mirror_vertex_index", "symmetric_head"]
