"""``tbexp render`` shows its progress and what it wrote; ``tbexp track`` says why a period-based scale is off."""

import re

import pytest

from tbexp.cli.commands.video import main


def test_render_shows_progress_and_reports_size_and_codec(tmp_path, capsys):
    clip = tmp_path / "clip.mp4"
    assert main(["render", str(clip), "--case", "case1", "--theta0", "1.0", "--duration", "0.5",
                 "--resolution", "320x240"]) == 0
    out = capsys.readouterr()
    assert "rendering" in out.err and "/121" in out.err  # a bar over the 121 frames
    size = float(re.search(r", ([0-9.]+) MB \((h264|mp4v)\)$", out.out.strip()).group(1))
    assert size == pytest.approx(clip.stat().st_size / 1e6, abs=0.051)


def test_track_explains_that_a_barrier_clip_gives_a_wrong_period_scale_and_what_the_length_gives(tmp_path, capsys):
    clip = tmp_path / "case2.mp4"
    assert main(["render", str(clip), "--case", "case2", "--theta0", "11.2", "--duration", "4", "--scale", "1000",
                 "--resolution", "640x480", "--no-progress"]) == 0
    capsys.readouterr()
    assert main(["track", str(clip)]) == 0
    out = capsys.readouterr().out
    scale = float(re.search(r"scale ([0-9.]+) px/m \(small-amplitude period", out).group(1))
    assert scale > 1.5 * 1000  # the impacts shorten the period: the free-pendulum length is too short
    assert "impacts on a barrier (Case 2) shorten the period" in out
    with_length = float(re.search(r"with the paper's 1.168 m it is ([0-9.]+) px/m", out).group(1))
    assert with_length == pytest.approx(1000, rel=0.01)  # the arm over the true length: the render's scale
