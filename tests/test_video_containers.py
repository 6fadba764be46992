"""Containers as they come: the decoded frames and their timestamps are the truth, not the header.

Each failure class of real recordings is reproduced with a rendered pendulum (the renderer's
frames re-encoded with PyAV): a header that announces more frames than decode (a phone's short
tail), an edit list cutting pre-roll, a wrong header frame rate, repeated frames (25p carried
in 50p), and a clip cut short (the one refusal).
"""

from __future__ import annotations

import fractions

import cv2
import numpy as np
import pytest
from helpers import real_clips_dir

import tbexp
from tbexp.cli.commands.video import main as video_main
from tbexp.sources import VideoError, render_video, track_video
from tbexp.sources.video.geometry import oscillation_period
from tbexp.sources.video.io import FramePass, inspect_stream, probe_video, repeated_frames

av = pytest.importorskip("av")

SCALE = 1100.0
RES = (480, 360)
FPS = 25


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """A 25 fps pendulum (8 s, 8°), its frames (BGR) and the true period of the swing."""
    sim = tbexp.simulate("case1", 8.0, duration=8.0, rate=250.0)
    path = tmp_path_factory.mktemp("containers") / "plain.avi"
    truth = render_video(sim, path, scale_px_per_m=SCALE, resolution=RES, fps=FPS, codec="MJPG",
                         background="wall", seed=3)
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    period, _ = oscillation_period(truth.t, truth.theta, hysteresis=0.05 * float(np.max(np.abs(truth.theta))))
    return frames, period


def _encode(frames, path, pts, time_base, *, rate=FPS, repeat=1, options=None):
    """The frames as H.264 (PyAV): frame ``i`` (each ``repeat`` times) at ``pts[i]`` in ``time_base``."""
    with av.open(str(path), "w", options=options or {}) as c:
        s = c.add_stream("libx264", rate=rate)
        s.width, s.height, s.pix_fmt = RES[0], RES[1], "yuv420p"
        s.time_base = time_base
        s.codec_context.time_base = time_base
        s.options = {"crf": "18", "bf": "0"}  # no B-frames: packets in presentation order
        j = 0
        for img in frames:
            for _ in range(repeat):
                f = av.VideoFrame.from_ndarray(img, format="bgr24")
                f.pts, f.time_base = int(pts[j]), time_base
                j += 1
                for p in s.encode(f):
                    c.mux(p)
        for p in s.encode():
            c.mux(p)
    return path


def _faststart(frames, path):
    """An mp4 whose index (moov) comes first: cutting its end drops packets the header still announces."""
    tb = fractions.Fraction(1, 12800)
    return _encode(frames, path, np.arange(len(frames)) * 512, tb, options={"movflags": "faststart"})


def _cut(src, dst, keep_packets):
    """``src`` cut just before the first byte of its packet number ``keep_packets`` (file order)."""
    with av.open(str(src)) as c:
        pos = sorted(p.pos for p in c.demux(c.streams.video[0]) if p.size)
    data = src.read_bytes()
    dst.write_bytes(data[: pos[keep_packets]])
    return dst


def _period_ok(rec, period):
    assert rec.meta["period"] == pytest.approx(period, rel=0.005)


def test_a_header_announcing_two_more_frames_gives_a_track(tmp_path, rendered):
    frames, period = rendered
    full = _faststart(frames, tmp_path / "full.mp4")
    clip = _cut(full, tmp_path / "phone.mp4", len(frames) - 2)
    info = probe_video(clip)
    assert info.n_frames == len(frames)
    rec = track_video(clip)
    q = rec.meta["quality"]
    assert info.n_frames - 6 <= q["frames_decoded"] < info.n_frames
    assert rec.meta["n_frames"] == q["frames_decoded"]
    assert len(q["container"]) == 1 and q["container"][0].startswith("short tail")
    assert f"{q['frames_decoded']} decode" in q["container"][0]
    assert rec.meta["rate"] == pytest.approx(FPS)
    _period_ok(rec, period)


def test_a_clip_cut_at_thirty_percent_is_refused_naming_file_and_frame(tmp_path, rendered, capsys):
    frames, _ = rendered
    full = _faststart(frames, tmp_path / "full.mp4")
    clip = _cut(full, tmp_path / "cut.mp4", int(0.3 * len(frames)))
    with pytest.raises(VideoError, match="truncated video") as exc:
        track_video(clip)
    assert exc.value.path == str(clip)
    assert 0 < exc.value.frame <= int(0.3 * len(frames))
    assert video_main(["track", str(clip)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(clip) in err and f"frame {exc.value.frame}" in err


def test_an_edit_list_cutting_pre_roll_is_tracked_on_the_decoded_frames(tmp_path, rendered):
    frames, period = rendered
    pre = 20  # frames before the clip's start: negative pts, cut by the mp4 muxer's edit list
    tb = fractions.Fraction(1, 12800)
    clip = _encode(frames, tmp_path / "edit.mp4", (np.arange(len(frames)) - pre) * 512, tb)
    info = probe_video(clip)
    assert info.n_frames == len(frames)
    rec = track_video(clip)
    q = rec.meta["quality"]
    assert q["frames_decoded"] == len(frames) - pre
    assert q["container"][0].startswith(f"edit list: the header counts {len(frames)} frames, {pre} of them pre-roll")
    assert rec.meta["rate"] == pytest.approx(FPS)
    _period_ok(rec, period)


def test_a_wrong_header_frame_rate_is_replaced_by_the_timestamps(tmp_path, rendered):
    frames, period = rendered
    tb = fractions.Fraction(1, 1000)  # Matroska: the header's rate (31.47) and the 40 ms timestamps disagree
    clip = _encode(frames, tmp_path / "rate.mkv", np.arange(len(frames)) * 40, tb, rate=fractions.Fraction(3147, 100))
    info = probe_video(clip)
    assert info.fps == pytest.approx(31.47)
    rec = track_video(clip)
    q = rec.meta["quality"]
    assert rec.meta["rate"] == pytest.approx(FPS) and q["fps_found"] == pytest.approx(FPS)
    assert q["fps_header"] == pytest.approx(31.47)
    assert any(line.startswith("wrong frame rate: the header claims 31.47 fps") and "25 fps (40 ms apart)" in line
               for line in q["container"])
    assert q["frames_decoded"] == len(frames) == rec.meta["n_frames"]
    _period_ok(rec, period)  # the header's rate would make it 26 % short


def test_repeated_frames_are_dropped_and_timed_at_the_content_rate(tmp_path, rendered):
    frames, period = rendered
    tb = fractions.Fraction(1, 12800)  # 25p carried in 50p: each frame written twice, 20 ms apart
    clip = _encode(frames, tmp_path / "doubled.mp4", np.arange(2 * len(frames)) * 256, tb, rate=2 * FPS, repeat=2)
    assert probe_video(clip).fps == pytest.approx(2 * FPS)
    rec = track_video(clip)
    q = rec.meta["quality"]
    assert q["frames_decoded"] == 2 * len(frames)
    assert q["repeated_frames_dropped"] == pytest.approx(len(frames), abs=2)
    assert rec.meta["n_frames"] == pytest.approx(len(frames), abs=2)
    assert rec.meta["rate"] == pytest.approx(FPS)
    assert np.diff(rec.meta["t_frames"]) == pytest.approx(np.full(rec.meta["n_frames"] - 1, 1 / FPS), abs=1e-6)
    assert any(line.startswith("repeated frames: every new frame is carried 2 times (25p in 50p")
               for line in q["container"])
    _period_ok(rec, period)


def test_a_plain_clip_has_no_container_findings(tmp_path, rendered):
    frames, period = rendered
    tb = fractions.Fraction(1, 12800)
    rec = track_video(_encode(frames, tmp_path / "plain.mp4", np.arange(len(frames)) * 512, tb))
    q = rec.meta["quality"]
    assert q["container"] == [] and q["repeated_frames_dropped"] == 0
    assert rec.meta["n_frames"] == len(frames)
    _period_ok(rec, period)


def test_tbexp_track_prints_one_line_per_container_finding(tmp_path, rendered, capsys):
    frames, _ = rendered
    tb = fractions.Fraction(1, 1000)
    clip = _encode(frames, tmp_path / "rate.mkv", np.arange(len(frames)) * 40, tb, rate=fractions.Fraction(3147, 100))
    assert video_main(["track", str(clip)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith(f"{clip}: {len(frames)} frames at 25 Hz")
    found = [line.strip() for line in out if line.strip().startswith("container: ")]
    assert len(found) == 2
    assert found[0].startswith("container: wrong frame count: the header announces")
    assert found[1].startswith("container: wrong frame rate: the header claims 31.47 fps")


def test_repeats_are_dropped_alike_when_the_first_frames_are_not_kept(tmp_path, rendered):
    frames, _ = rendered
    tb = fractions.Fraction(1, 12800)
    clip = str(_encode(frames[:60], tmp_path / "doubled.mp4", np.arange(120) * 256, tb, rate=2 * FPS, repeat=2))
    kept = FramePass(clip)
    first = [kept.frame(k).copy() for k in range(10)]
    rest = [f.copy() for _, f in kept.frames(0)]
    again = FramePass(clip, keep_bytes=0)  # nothing kept: the clip is decoded again, dropping the repeats
    assert np.array_equal(again.frame(3), first[3])
    rest2 = [f.copy() for _, f in again.frames(0)]
    assert (kept.pattern.repeat, kept.pattern.phase) == (again.pattern.repeat, again.pattern.phase) == (2, 0)
    assert len(rest) == len(rest2) == 60 and kept.raw_index == again.raw_index
    assert all(np.array_equal(a, b) for a, b in zip(rest, rest2, strict=True))
    assert all(np.array_equal(a, b) for a, b in zip(first, rest[:10], strict=True))
    assert kept.stream.repeats == again.stream.repeats == 60 and kept.stream.content_fps == pytest.approx(FPS)


def test_repeated_frames_finds_a_three_frame_cycle_among_noisy_changes():
    rng = np.random.default_rng(4)
    d = np.where(np.arange(48) % 3 == 1, 4.0, 0.3) + rng.normal(0, 0.05, 48)  # 20p carried in 60p
    d[0] = np.nan
    pattern = repeated_frames(d)
    assert (pattern.repeat, pattern.phase) == (3, 1)
    assert pattern.ratio == pytest.approx(0.3 / 4.0, abs=0.02)
    assert 0.3 < pattern.threshold < 4.0


def test_repeated_frames_finds_none_in_a_swing_that_slows_at_its_turning_points():
    k = np.arange(48)
    # a bob's change per frame falls toward the noise floor twice a period (25 fps, 1.33 s): no cycle
    d = 0.4 + 3.0 * np.abs(np.cos(2 * np.pi * k / 33.0))
    assert repeated_frames(d) is None


def _real_clips():
    return real_clips_dir()


@pytest.mark.skipif(_real_clips() is None, reason="no real-clips folder (../shared/real-clips) here")
@pytest.mark.parametrize("name", ["steel-ball-green-backdrop-25fps.mp4", "two-rod-pendulums-iphone-30fps.mov"])
def test_the_real_clips_decode_to_the_references_frames_and_rate(name):
    folder = _real_clips()
    clip = folder / name
    ref = np.load(folder / (clip.stem + ".truth.npz"))
    st = inspect_stream(clip)
    assert st.frames == ref["frame"].size and st.repeats == 0
    assert st.content_fps == pytest.approx(float(ref["fps"]), rel=1e-3)
    # the header's rate as OpenCV reports it: the container's claim (OpenCV >= 4.9), or already
    # the stream's own rate (OpenCV 4.8 reads another field of the same header)
    assert st.header_fps == pytest.approx(float(ref["fps_container"]), rel=1e-6) or \
        st.header_fps == pytest.approx(st.content_fps, rel=1e-3)


def test_the_overlay_marks_the_bob_on_the_repeated_frames_too(tmp_path, rendered):
    from tbexp.sources.video.overlay import write_overlay

    frames, _ = rendered
    tb = fractions.Fraction(1, 12800)
    clip = _encode(frames, tmp_path / "doubled.mp4", np.arange(2 * len(frames)) * 256, tb, rate=2 * FPS, repeat=2)
    rec = track_video(clip, figures=False)
    m = rec.meta
    numbers = np.asarray(m["frames"])
    out = write_overlay(rec, tmp_path / "overlay.mp4")
    cap = cv2.VideoCapture(out)
    r = int(2 * m["bob_diameter_px"]) + 4
    checked = 0
    k = -1
    while True:
        ok, img = cap.read()
        if not ok:
            break
        k += 1
        if k in set(numbers[:60]) or not numbers[0] < k < numbers[59]:
            continue  # a repeated frame of the track's first 60 content frames
        i = int(np.searchsorted(numbers, k, side="right")) - 1
        x, y = int(round(m["x_px"][i])), int(round(m["y_px"][i]))
        box = img[max(0, y - r): y + r, max(0, x - r): x + r].astype(int)
        red = (box[:, :, 2] - np.maximum(box[:, :, 0], box[:, :, 1])) > 60
        assert red.sum() >= 10, k  # the circle and cross drawn around the repeated frame's bob
        checked += 1
    cap.release()
    assert checked >= 50
