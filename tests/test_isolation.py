"""The test run never touches the user's cache."""
from __future__ import annotations

import os
from pathlib import Path

from fapplayer.cache import cache_dir


def test_the_dffd_cache_of_a_test_is_a_temporary_folder_of_this_run():
    here = cache_dir()
    assert "FAPPLAYER_CACHE_DIR" in os.environ
    assert Path.home() / ".cache" not in here.parents and here != Path.home() / ".cache" / "fapplayer"
    assert "fapplayer-cache" in str(here)
