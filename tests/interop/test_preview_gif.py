"""`dyntex render --preview-gif`, checked by Pillow's GIF decoder (not OpenImageIO's).

OpenImageIO 2.4's GIF reader composites the delta-encoded frames that its own writer makes
wrongly (stale pixels along moving edges, ~0.3 % of a frame), so the animation is decoded here
by Pillow, which follows the GIF disposal rules:
- one frame per plate, in frame order, 640 px wide (the previews scaled down), looping forever,
  40 ms a frame (GIF counts in 1/100 s: 24 fps plays at 25);
- each frame is its preview PNG over black, scaled down, within the 256-colour palette's
  dithering;
- the same bytes whatever the thread count;
- a plate kept by --skip-existing whose preview was deleted gets it back, from the plate.
"""
import os
import pathlib
import subprocess

import numpy as np
import pytest
from PIL import Image, ImageSequence

SRC = pathlib.Path(os.environ.get("DYNTEX_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
TOOL = os.environ.get("DYNTEX_TOOL", str(SRC / "build" / "tool" / "dyntex"))
SHOT = SRC / "pipeline_examples" / "grass" / "grass.shot.json"
FRAMES = list(range(1001, 1013))


def _dyntex(*args, cwd):
    r = subprocess.run([TOOL, *map(str, args)], cwd=cwd, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return r


@pytest.fixture(scope="module")
def renders(tmp_path_factory):
    d = tmp_path_factory.mktemp("gif")
    _dyntex("-q", "bake", SHOT, "-o", d / "grass.motion.json", cwd=d)
    for threads in (1, 2):
        _dyntex("-q", "-j", threads, "render", SHOT, "--motion", d / "grass.motion.json", "--frames", "1001-1012",
                "--single-part", "--preview-gif", "-o", d / f"t{threads}" / "grass.####.exr", cwd=d)
    return d


def _frames(gif):
    with Image.open(gif) as im:
        info = dict(im.info)
        frames = [np.asarray(f.convert("RGB"), dtype=np.float64) for f in ImageSequence.Iterator(im)]
    return info, frames


def _expected(png, size):
    rgba = np.asarray(Image.open(png).convert("RGBA"), dtype=np.float64)
    over_black = (rgba[..., :3] * rgba[..., 3:] / 255.0).round().astype(np.uint8)
    return np.asarray(Image.fromarray(over_black).resize(size, Image.LANCZOS), dtype=np.float64)


def test_one_frame_per_plate_in_order_and_looping(renders):
    gif = renders / "t1" / "preview" / "grass.1001-1012.gif"
    info, frames = _frames(gif)
    assert len(frames) == len(FRAMES)
    assert frames[0].shape == (360, 640, 3)  # the 1280 x 720 canvas, halved
    assert info.get("loop") == 0
    assert info.get("duration") == 40
    for k, f in enumerate(FRAMES):
        want = _expected(renders / "t1" / "preview" / f"grass.{f}.png", (640, 360))
        err = np.abs(frames[k] - want)
        assert err.mean() < 3.0, (f, err.mean())
        assert (err.max(axis=2) > 64).mean() < 0.005, f
        # In order: each frame is nearer its own preview than its neighbours'.
        for other in (f - 1, f + 1):
            if other in FRAMES:
                near = _expected(renders / "t1" / "preview" / f"grass.{other}.png", (640, 360))
                assert np.abs(frames[k] - near).mean() > err.mean(), (f, other)


def test_same_bytes_whatever_the_thread_count(renders):
    a = (renders / "t1" / "preview" / "grass.1001-1012.gif").read_bytes()
    b = (renders / "t2" / "preview" / "grass.1001-1012.gif").read_bytes()
    assert a == b


def test_kept_plates_get_their_preview_back(renders):
    d = renders / "t2"
    png = d / "preview" / "grass.1005.png"
    before = np.asarray(Image.open(png).convert("RGBA"), dtype=np.int16)
    png.unlink()
    r = _dyntex("-j", 2, "render", SHOT, "--motion", renders / "grass.motion.json", "--frames", "1001-1012",
                "--single-part", "--preview-gif", "--skip-existing", "-o", d / "grass.####.exr", cwd=renders)
    assert "12 complete plates kept" in r.stdout + r.stderr
    after = np.asarray(Image.open(png).convert("RGBA"), dtype=np.int16)
    # From the half-float plate instead of the float frame: at most a code value apart.
    assert np.abs(after - before).max() <= 1
    _, frames = _frames(d / "preview" / "grass.1001-1012.gif")
    assert len(frames) == len(FRAMES)
