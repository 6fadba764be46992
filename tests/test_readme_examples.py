"""The README's Python example runs as written (after ``import tbexp`` only).

Its ``track_video("rep01.mp4")`` line needs a clip: the test renders a short 240 fps one of
the same case under that name in a scratch folder and runs the block there.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)


def test_readme_python_example_runs_as_written(tmp_path, monkeypatch):
    import tbexp
    from tbexp.sources.render import render_video

    (block,) = _python_blocks()
    assert 'track_video("rep01.mp4")' in block
    short = tbexp.simulate("case2", 11.2)
    render_video(short, tmp_path / "rep01.mp4", resolution=(640, 360), scale_px_per_m=1300.0, fps=240.0,
                 duration=3.0)
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(block, "README.md", "exec"), scope)  # noqa: S102 - the README's own example
    # the block's track_video line ran on the clip
    tracked = scope["rec"]
    assert tracked.t[-1] > 2.5
    # the tracked angle follows the simulated one (the renderer's truth) to a fraction of a degree
    truth = np.interp(tracked.t, short.t, short.theta)
    assert np.sqrt(np.mean(np.degrees(tracked.theta - truth) ** 2)) < 0.2
