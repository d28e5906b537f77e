"""The page in a real browser: headless Chromium plays it without console errors.

Chromium draws WebGL in software here (SwiftShader); without that a headless
screenshot is blank white. Skipped, with the reason, where Chromium is absent;
``.ci/run`` installs Debian's package where apt-get is available.
"""

import io
import time

import numpy as np
import pytest
from PIL import Image

from chromium_page import Page, find_chromium
from tlqr_drake.diagrams.simulate import simulate
from tlqr_drake.plotting.animation import AnimatedRun, animation_html

CHROMIUM = find_chromium()
pytestmark = [pytest.mark.browser,
              pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed "
                                 "(apt-get install chromium)")]

#: Resolves once the page has rendered two more frames (what the screenshot shows is drawn).
TWO_FRAMES = ("new Promise(done => requestAnimationFrame(() => "
              "requestAnimationFrame(() => done(1))))")


def _pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)


def test_the_page_plays_in_chromium_without_errors(car, tmp_path):
    runs = [AnimatedRun.from_result(simulate(car, name, 0.4, 0), name.upper())
            for name in ("tlqr", "tlqr2")]
    page_file = tmp_path / "car.html"
    page_file.write_text(animation_html(car, runs, "car in a browser"))
    with Page(CHROMIUM, width=800, height=600) as page:
        page.open(page_file)
        # The recording is loaded once the animator holds one action per animated node.
        actions = page.wait_for("viewer.animator.actions.length")
        assert page.evaluate("viewer.animator.duration") == pytest.approx(car.horizon * car.dt)
        page.evaluate("viewer.animator.pause(); viewer.animator.seek(0); viewer.set_dirty(); 1")
        page.evaluate(TWO_FRAMES)
        first = _pixels(page.screenshot())
        page.evaluate("viewer.animator.play(); 1")
        time.sleep(1.0)
        page.evaluate("viewer.animator.pause(); viewer.set_dirty(); 1")
        played = page.evaluate("viewer.animator.time")
        page.evaluate(TWO_FRAMES)
        later = _pixels(page.screenshot())
        assert page.console_errors == []
    assert actions > 2 * car.horizon  # every trail segment is animated, besides the robots
    assert first.shape == (600, 800, 3)
    for image in (first, later):
        # Not the blank white page of a browser without WebGL: a 3D scene in many shades.
        assert (image.min(axis=-1) > 245).mean() < 0.5
        assert len(np.unique(image.reshape(-1, 3), axis=0)) > 200
    assert 0.5 <= played <= car.horizon * car.dt
    changed = (np.abs(first - later).sum(axis=-1) > 30).mean()
    assert changed > 0.002, f"only {changed:.2%} of the pixels changed after {played:.2f} s"
