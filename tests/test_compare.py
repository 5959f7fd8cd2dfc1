"""Image comparison: scores, tolerance parsing, heat-map, the CLI's exit codes, the pytest helper."""
from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from fapplayer.cli import main
from fapplayer.errors import FapplayerError
from fapplayer.output.compare import Tolerance, compare_images, diff_heatmap, load_rgb
from fapplayer.images import save_png


def picture(seed=0) -> np.ndarray:
    """A smooth test picture with some structure (gradients and a disc)."""
    y, x = np.mgrid[0:120, 0:160]
    img = np.stack([x * 1.5, y * 2.0, 128 + 60 * np.sin(x / 9.0 + y / 13.0)], axis=2)
    img[(x - 80) ** 2 + (y - 60) ** 2 < 30 ** 2] = (230, 180, 150)
    return img.clip(0, 255).astype(np.uint8)


def test_identical_images_score_perfectly():
    a = picture()
    c = compare_images(a, a.copy())
    assert c.psnr == float("inf") and c.ssim == 1.0 and c.patch_ssim == 1.0 and c.max_diff == 0
    assert c.passes(Tolerance())


def test_small_noise_passes_but_a_local_break_fails():
    a = picture()
    rng = np.random.default_rng(1)
    noisy = (a + rng.integers(-2, 3, a.shape)).clip(0, 255).astype(np.uint8)
    assert compare_images(noisy, a).passes(Tolerance())
    broken = a.copy()
    broken[54:60, 76:82] = (200, 120, 110)  # a small blemish: 0.2 % of the pixels
    c = compare_images(broken, a)
    assert c.psnr > 30 and c.ssim > 0.95  # the mean scores alone would let it through ...
    assert not c.passes(Tolerance())  # ... the worst patch does not
    assert any("worst-patch" in f for f in c.failures(Tolerance()))


def test_tolerance_parse():
    assert Tolerance.parse(None) == Tolerance()
    t = Tolerance.parse("psnr=25, ssim=0.9")
    assert (t.psnr, t.ssim, t.patch_ssim) == (25, 0.9, Tolerance().patch_ssim)
    assert Tolerance.parse("patch=0.2").patch_ssim == 0.2
    with pytest.raises(FapplayerError, match="bad tolerance item"):
        Tolerance.parse("mse=3")
    with pytest.raises(FapplayerError, match="expected a number"):
        Tolerance.parse("psnr=high")


def test_heatmap_marks_only_the_change():
    a = picture()
    b = a.copy()
    b[10:20, 10:30] = 0
    h = diff_heatmap(a, b)
    assert h.shape == a.shape and h.dtype == np.uint8
    assert h[15, 20, 0] > 200 and h[15, 20, 1] > 200  # strong change: hot (yellow-white)
    assert h[100, 140].max() < 100  # unchanged: dim grey
    assert np.ptp(h[100, 140]) == 0


def test_cli_compare_exit_codes_and_diff(tmp_path, capsys):
    a, b = tmp_path / "a.png", tmp_path / "b.png"
    save_png(picture(), a)
    broken = picture()
    broken[40:80, 60:100] = 0
    save_png(broken, b)
    assert main(["compare", str(a), str(a)]) == 0
    assert "within tolerance" in capsys.readouterr().out
    d = tmp_path / "d.png"
    assert main(["compare", str(a), str(b), "--diff", str(d)]) == 1
    assert "BEYOND tolerance" in capsys.readouterr().out
    assert load_rgb(d).shape == (120, 160, 3)
    assert main(["compare", str(a), str(b), "--tolerance", "psnr=0,ssim=0,patch=-1"]) == 0
    Image.new("RGB", (10, 10)).save(tmp_path / "small.png")
    assert main(["compare", str(a), str(tmp_path / "small.png")]) == 1
    assert "sizes differ" in capsys.readouterr().out


def test_cli_compare_bad_files(tmp_path, capsys):
    (tmp_path / "x.png").write_text("not a png")
    assert main(["compare", str(tmp_path / "x.png"), str(tmp_path / "x.png")]) == 2
    assert "x.png: image cannot be read" in capsys.readouterr().err
    assert main(["compare", str(tmp_path / "none.png"), str(tmp_path / "x.png")]) == 2
    assert "none.png: image not found" in capsys.readouterr().err


def test_imagecheck_helper(tmp_path, monkeypatch):
    from imagecheck import UPDATE_ENV, assert_images_close

    golden = tmp_path / "g.png"
    monkeypatch.setenv(UPDATE_ENV, "1")
    assert_images_close(picture(), golden)  # writes it
    monkeypatch.delenv(UPDATE_ENV)
    assert assert_images_close(picture(), golden).ssim == 1.0
    broken = picture()
    broken[40:80, 60:100] = 0
    with pytest.raises(pytest.fail.Exception, match="differs from its golden"):
        assert_images_close(broken, golden)
    with pytest.raises(pytest.fail.Exception, match="make golden"):
        assert_images_close(picture(), tmp_path / "missing.png")
