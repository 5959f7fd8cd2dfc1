"""Playing: a stream on a face to video (player.py), picture sheets (sheet.py), the demo reel (reel.py)."""
from .player import PlayResult, play

__all__ = ["PlayResult", "play"]
