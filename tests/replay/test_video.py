"""GIF and MP4 of an episode: one frame per step, annotated, the decider outlined."""

import sys

import numpy as np
import pytest
from PIL import Image

from modarb.replay import MissingExtraError, check_formats, write_gif, write_mp4
from modarb.replay.video import CAPTION_H, DECIDER_RGB, FPS, HOLD_LAST_S, annotated_frame, caption


def test_caption_names_step_reward_and_action(episode):
    st = episode.steps[3]
    first, second = caption(episode, st)
    assert first == f"step 3/50   reward so far {st.reward:+g}   prizes {st.collected}/12"
    inst = st.explanation.instances[st.explanation.decider]
    assert second == f"action {st.action_name} (selection: {inst.cls} at {inst.position} decided)"
    assert caption(episode, episode.steps[-1])[1] == "truncated (selection)"


def test_frame_outlines_the_decider_and_keeps_the_map(episode):
    st = episode.steps[4]
    img = annotated_frame(episode, 4)
    k = 2  # a 217-pixel map is doubled to reach 400 pixels
    assert img.shape == (CAPTION_H + 217 * k + 6, 217 * k, 3)
    r, c = st.explanation.instances[st.explanation.decider].position
    side = 24 * k
    top, left = CAPTION_H + r * side, c * side
    edge = img[top, left : left + side]  # the cell's top border
    assert (edge == DECIDER_RGB).all(axis=1).mean() > 0.9
    # Away from the decider and the agent's arrow, the map is the env's frame, enlarged.
    big = np.repeat(np.repeat(st.frame, k, axis=0), k, axis=1)
    far = [(rr, cc) for rr in range(9) for cc in range(9) if abs(rr - r) > 1 or abs(cc - c) > 1]
    ar, ac = st.explanation.agent
    far = [(rr, cc) for rr, cc in far if abs(rr - ar) > 1 or abs(cc - ac) > 1]
    for rr, cc in far:
        sl = np.s_[rr * side + 1 : (rr + 1) * side, cc * side + 1 : (cc + 1) * side]
        np.testing.assert_array_equal(img[CAPTION_H:][sl], big[sl])


def test_gif_has_one_exact_frame_per_step(episode, tmp_path):
    path = write_gif(episode, tmp_path / "ep.gif")
    with Image.open(path) as im:
        assert im.n_frames == episode.n_steps + 1
        assert im.size == annotated_frame(episode, 0).shape[1::-1]
        durations = []
        for t in (0, 7, episode.n_steps):
            im.seek(t)
            got = np.asarray(im.convert("RGB"))
            np.testing.assert_array_equal(got, annotated_frame(episode, t))
            durations.append(im.info["duration"])
    assert durations == [1000 / FPS, 1000 / FPS, 1000 * HOLD_LAST_S]


def test_mp4_has_one_frame_per_step_at_a_codec_friendly_size(episode, tmp_path):
    import imageio.v2 as iio

    path = write_mp4(episode, tmp_path / "ep.mp4")
    h, w = annotated_frame(episode, 0).shape[:2]
    with iio.get_reader(path) as reader:
        assert reader.get_meta_data()["fps"] == FPS
        frames = list(reader.iter_data())  # list(reader) asks its length: inf
    assert len(frames) == episode.n_steps + 1
    assert frames[0].shape == (-(-h // 16) * 16, -(-w // 16) * 16, 3)
    for t in (0, 20, episode.n_steps):
        got = frames[t][:h, :w].astype(int)
        # H.264 is lossy: each frame is within a small mean error of its own step only.
        assert np.abs(got - annotated_frame(episode, t)).mean() < 1.5
    assert np.abs(frames[0][:h, :w].astype(int) - annotated_frame(episode, 1)).mean() > 2.0


def test_formats_are_checked_and_mp4_names_the_video_extra(monkeypatch):
    assert check_formats(["html", "gif", "html"]) == ("html", "gif")
    with pytest.raises(ValueError, match="formats must be among gif, mp4, html; got 'png'"):
        check_formats(["png"])
    with pytest.raises(ValueError, match="at least one"):
        check_formats([])
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(MissingExtraError, match=r"'video' extra .*modarb\[video\]"):
        check_formats(["gif", "mp4"])
