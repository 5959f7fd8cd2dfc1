"""glTF 2.0 export of FAP animation: a face's Animator linearised into joints and morph targets
(linear.py), written as a .glb by our own writer (gltf.py, document.py), with a numpy reference
player for round trips (sample.py). `export_animation` and `export_face` are what `fapplayer
export` runs."""
from .animation import ExportResult, export_animation, export_face

__all__ = ["ExportResult", "export_animation", "export_face"]
