"""What every mesh-format loader returns, and the texture reading they share."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ...errors import FaceFormatError
from ...images import open_image
from ..model import FacePart


@dataclass
class MeshFile:
    """The parts read from one mesh file, before roles and feature points are attached."""

    path: Path
    parts: dict[str, FacePart]
    # Other names a part is known by in the file (VRML geometry/coordinate DEF names, which is
    # what Xface FDP files refer to), mapped to the part's name.
    aliases: dict[str, str] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    # Every other file the reader read, as (what it is, path): material libraries, textures,
    # buffers; and the ones it looked for and did not find (a missing texture). A command's
    # inputs (no output may be one of them), and what a batch's resume compares.
    sources: list[tuple[str, Path]] = field(default_factory=list)
    absent: list[Path] = field(default_factory=list)

    def part_name(self, name: str) -> str | None:
        """The part called `name` directly or through an alias, else None."""
        if name in self.parts:
            return name
        if name in self.aliases:
            return self.aliases[name]
        if name.endswith("-FACES"):  # Xface names the geometry node; other exporters the object
            return self.part_name(name[: -len("-FACES")])
        return None


def load_texture(path: Path, *, owner: Path, item: str, warnings: list[str] | None = None,
                 tga_stored_top_down: bool = False, mesh: MeshFile | None = None):
    """A PIL image the right way up (RGB or RGBA), or None with a warning when the file is missing.

    `mesh`: the mesh file it belongs to, which records the texture among its sources (and takes
    the warning, when `warnings` is not given).

    An existing file that cannot be decoded is an error: falling back silently would hide a
    broken asset, while a missing one is the common case of a model copied without its images.
    `tga_stored_top_down`: take a TGA's rows in stored order, top first, whatever its header's
    origin flag says (see vrml.py for why).
    """
    from PIL import Image

    if warnings is None:
        warnings = mesh.warnings if mesh is not None else []
    if not path.exists():
        warnings.append(f"{owner}: {item}: texture {path.name!r} not found at {path}; using the flat material colour")
        if mesh is not None:
            mesh.absent.append(path)
        return None
    if mesh is not None:
        mesh.sources.append((f"texture {path.name}", path))
    try:
        image = open_image(path, f"texture {path.name!r}", FaceFormatError)
    except FaceFormatError as exc:  # named by the face that asks for it
        raise FaceFormatError(f"{item}: {exc.reason}", owner) from None
    # PIL applied the file's own row order (TGA bottom-up), so this is right way up
    if tga_stored_top_down and image.format == "TGA" and image.info.get("orientation", 1) < 0:
        image = image.transpose(Image.Transpose.FLIP_TOP_BOTTOM)
    return rgb_or_rgba(image)


def rgb_or_rgba(image):
    """`image` as RGBA when it has any alpha (an alpha band or a transparent palette entry), else RGB."""
    has_alpha = image.mode in ("RGBA", "LA", "PA") or "transparency" in image.info
    return image.convert("RGBA" if has_alpha else "RGB")


