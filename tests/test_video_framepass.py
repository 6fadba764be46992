"""``io.FramePass``: one decoding pass whose first frames are looked at twice, the same frames as two passes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tbexp.sources import VideoError
from tbexp.sources.video.io import FramePass, open_video, probe_video, read_frames


def _clip(path, n=40, w=96, h=64):
    """An MJPG clip whose frames differ (a moving square on noise)."""
    rng = np.random.default_rng(0)
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (w, h))
    for k in range(n):
        img = rng.integers(60, 120, (h, w, 3)).astype(np.uint8)
        cv2.rectangle(img, (2 * k % w, 10), (2 * k % w + 12, 22), (250, 250, 250), -1)
        vw.write(img)
    vw.release()
    return path


def _two_passes(path):
    """The luma frames and times of a plain pass."""
    info = probe_video(path)
    cap = open_video(str(path), luma=True)
    times: list[float] = []
    frames = [f.copy() for _, f in read_frames(cap, info, times=times)]
    cap.release()
    return frames, times


@pytest.mark.parametrize("keep_bytes", [2**30, 5 * 96 * 64], ids=["kept", "budget-exceeded"])
def test_replayed_frames_equal_a_fresh_decode(tmp_path, keep_bytes):
    path = _clip(tmp_path / "clip.avi")
    want, want_t = _two_passes(path)
    fp = FramePass(str(path), probe_video(path), keep_bytes=keep_bytes)
    look = [fp.frame(k).copy() for k in range(12)]  # the detection's look
    for k in range(12):
        assert np.array_equal(look[k], want[k])
    got = [(k, f.copy()) for k, f in fp.frames(3)]
    assert [k for k, _ in got] == list(range(3, len(want)))
    for k, f in got:
        assert np.array_equal(f, want[k]), k
    assert fp.times == want_t


def test_a_second_longer_look_sees_the_same_frames(tmp_path):
    path = _clip(tmp_path / "clip.avi")
    want, _ = _two_passes(path)
    fp = FramePass(str(path), probe_video(path), keep_bytes=8 * 96 * 64)
    for k in range(6):
        fp.frame(k)
    for k in range(20):  # past the budget: the start is decoded again
        assert np.array_equal(fp.frame(k), want[k]), k
    assert fp.frame(len(want)) is None  # past the clip's end


def test_a_truncated_clip_is_reported_at_the_end_of_the_pass(tmp_path):
    path = _clip(tmp_path / "clip.avi")
    info = probe_video(path)
    cut = tmp_path / "cut.avi"
    data = path.read_bytes()
    cut.write_bytes(data[: int(0.6 * len(data))])
    fp = FramePass(str(cut), probe_video(cut))
    fp.frame(3)  # the look itself does not check the count
    with pytest.raises(VideoError, match="truncated") as exc:
        for _ in fp.frames(0):
            pass
    assert 0 < exc.value.frame < info.n_frames and exc.value.path == str(cut)
