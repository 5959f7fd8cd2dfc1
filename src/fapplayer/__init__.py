"""fapplayer: play and render MPEG-4 facial animation (FAP streams) with DFFD."""
from .errors import FapFormatError, FapplayerError
from .version import __version__

__all__ = ["FapFormatError", "FapStream", "FapplayerError", "__version__", "read_fap", "write_fap"]

# The stream names load numpy; loaded when first used, `import fapplayer.cli` stays light, so the
# command line's stop-signal handlers are in place a few ms after start instead of 0.3 s.
_STREAM_NAMES = ("FapStream", "read_fap", "write_fap")


def __getattr__(name: str):
    if name in _STREAM_NAMES:
        from . import stream

        return getattr(stream, name)
    raise AttributeError(f"module 'fapplayer' has no attribute {name!r}")
