"""Live recordings (video/recording.py) become steady-rate Animations."""
from __future__ import annotations

import numpy as np
import pytest

from sketchrig_nb.video.recording import LiveRecording, held_samples


def test_held_samples_take_the_latest_pose_at_or_before_each_frame():
    times = [0.0, 0.04, 0.12, 0.13, 0.20]
    assert held_samples(times, 25).tolist() == [0, 1, 1, 2, 3, 4]   # frames at 0, .04, .08, .12, .16, .20
    assert held_samples([1.0], 25).tolist() == [0]
    rng = np.random.default_rng(29)
    for _ in range(20):
        times = np.cumsum(rng.uniform(0, 0.1, 40))
        pick = held_samples(times, 30)
        grid = times[0] + np.arange(len(pick)) / 30
        assert np.all(times[pick] <= grid + 1e-9)
        after = np.minimum(pick + 1, len(times) - 1)
        assert np.all((pick == len(times) - 1) | (times[after] > grid - 1e-9))
        assert grid[-1] <= times[-1] + 1e-9 < grid[-1] + 1 / 30


def test_a_recording_with_dropped_frames_plays_back_in_the_time_it_was_made(tmp_path):
    recording = LiveRecording(["a", "b"])
    for k in (0, 1, 3, 4, 7):                               # frames 2, 5, 6 dropped by the source
        recording.append([k, -k], k / 25, pixel_error=0.5, seconds=0.01, lost=k == 4, message=f"f{k}")
    animation = recording.animation(25)
    assert animation.n_frames == 8 and animation.fps == 25
    assert animation.x[:, 0].tolist() == [0, 1, 1, 3, 4, 4, 4, 7]
    assert animation.lost.tolist() == [False] * 4 + [True] * 3 + [False]
    assert animation.messages[2] == "f1" and np.isnan(animation.energy).all()
    animation.to_csv(tmp_path / "a.csv")
    assert (tmp_path / "a.csv").read_text().splitlines()[0] == "frame,time_s,a,b"


@pytest.mark.parametrize("call, expected", [
    (lambda r: r.animation(25), "nothing was recorded"),
    (lambda r: r.append([0.0], 0.0), "x must have length 2, got 1"),
    (lambda r: (r.append([0, 0], 1.0), r.append([0, 0], 0.5)), "in capture order"),
])
def test_bad_recordings_are_refused(call, expected):
    with pytest.raises(ValueError, match=expected):
        call(LiveRecording(["a", "b"]))
