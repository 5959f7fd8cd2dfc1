"""pytest helper: a headless Chromium for a module's browser tests, or a skip that says why."""
from __future__ import annotations

import pytest


def start_chromium(size: tuple[int, int]):
    """A headless Chromium of `size` (fapplayer.web.headless), or skip: not installed, or not starting here."""
    from fapplayer.web.headless import BrowserError, Chromium, find_chromium

    if find_chromium() is None:
        pytest.skip("Chromium is not installed (Debian: apt-get install chromium; `make setup` installs it)")
    try:
        return Chromium(size)
    except BrowserError as exc:
        pytest.skip(f"Chromium does not start here: {exc}")
