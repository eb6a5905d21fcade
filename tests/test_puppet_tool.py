"""PuppetTool without a browser: frames from a clip or a simulated page, a stand-in pipeline, core state checked.

The stand-in (:class:`StandInPipeline`, tests only) has LivePipeline's
interface and makes the pose from the frame's brightness, so what reaches
the view is known exactly; one test runs the real pipeline on a GRID clip.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np
import pytest
from browser_app.app import sheet_face
from test_webcam import Page, frame_image

from sketchrig_nb._validation import InputError
from sketchrig_nb.video import Animation, ClipSource
from sketchrig_nb.widgets import PuppetTool, Webcam


@dataclass(frozen=True)
class Step:
    index: int
    x: np.ndarray
    status: str
    message: str
    seconds: dict = field(default_factory=dict)
    pixel_error: float = 0.5


class StandInPipeline:
    """LivePipeline's interface: two neutral frames, then jawOpen = the frame's mean brightness / 255."""

    def __init__(self, rig, neutral_frames=2):
        self.rig, self.neutral_frames = rig, neutral_frames
        self.rest = np.asarray(rig.rest, float)
        self.pushed = self.neutrals = self.resets = 0
        self._collected = 0

    def push(self, image):
        if image.ndim != 3 or image.dtype != np.uint8:
            raise InputError(f"image must be (H, W, 3) uint8, got {image.shape} {image.dtype}")
        index, self.pushed = self.pushed, self.pushed + 1
        if self._collected < self.neutral_frames:
            self._collected += 1
            return Step(index, self.rest.copy(), "neutral", "Hold a neutral face.")
        x = self.rest.copy()
        x[0] = image.mean() / 255
        x[2] = 1 - x[0]
        return Step(index, x, "posed", "Following the face.")

    def set_neutral(self):
        self.neutrals += 1
        self._collected = 0

    def reset(self):
        self.resets += 1


def clip(values, size=(32, 24)):
    """Frames of uniform brightness ``values`` (BGR uint8)."""
    return np.stack([np.full((size[1], size[0], 3), v, np.uint8) for v in values])


@pytest.fixture
def rig():
    return sheet_face(21)


def test_clip_frames_are_posed_corrected_and_shown(rig):
    values = [0, 0, 51, 102, 153, 204]
    source = ClipSource(clip(values), fps=25)
    tool = PuppetTool(rig, source=source, pipeline=StandInPipeline(rig), width=200, height=200)
    assert tool.features == {}                      # no landmarks on the stand-in: holds by parameter name
    source.run(realtime=False)
    tool.viewport.flush()
    assert tool.frames_posed == 6 and tool.live_status == "posed" and tool.message == "Following the face."
    expected = np.array([0.8, 0.0, 0.2])
    assert np.allclose(tool._shown, expected)
    assert np.allclose(tool.viewport.vertices, rig.deform(expected))
    tool.set_gain(0.5)
    tool._on_frame(clip([204])[0], 6, 0.24)
    assert np.allclose(tool._shown, 0.5 * expected)  # rest is 0: the motion halved
    assert tool.gain_slider.value == 0.5


def test_a_hold_keeps_parameters_whatever_the_camera_does(rig):
    tool = PuppetTool(rig, source=ClipSource(clip([0, 0, 0])), pipeline=StandInPipeline(rig, neutral_frames=0))
    tool._on_frame(clip([102])[0], 0, 0.0)
    tool.hold(["browUp"])                            # at the pose on screen: 0.6
    assert tool.held == ["browUp"]
    tool._on_frame(clip([204])[0], 1, 0.04)
    assert np.allclose(tool._shown, [0.8, 0.0, 0.6])
    tool.hold(["browUp"], x=[0.0, 0.0, 0.25])        # a pose from elsewhere (a PosingTool's x)
    assert np.isclose(tool._shown[2], 0.25)
    slider = tool.slider_panel.sliders[0]
    slider.value = 0.3                               # a person moves jawOpen's slider: it is held there
    tool._on_frame(clip([255])[0], 2, 0.08)
    assert np.allclose(tool._shown, [0.3, 0.0, 0.25]) and tool.held == ["jawOpen", "browUp"]
    tool.release()
    tool._on_frame(clip([255])[0], 3, 0.12)
    assert np.allclose(tool._shown, [1.0, 0.0, 0.0]) and tool.held == []
    with pytest.raises(InputError, match="unknown parameter names \\['nose'\\]"):
        tool.hold(["nose"])
    with pytest.raises(InputError, match="feature must be one of"):
        tool.hold("brows")


def test_record_makes_an_animation_and_save_writes_csv_npz_and_glb(rig, tmp_path):
    from sketchrig_nb.gltf import load_gltf_rig

    source = ClipSource(clip([0, 0, 51, 102, 153, 204, 255]), fps=25)
    tool = PuppetTool(rig, source=source, pipeline=StandInPipeline(rig))
    with pytest.raises(InputError, match="nothing to save yet"):
        tool.save(tmp_path / "none")
    tool.record_button.value = True
    assert tool.recording
    source.run(realtime=False)
    tool.record_button.value = False
    animation = tool.recorded
    assert isinstance(animation, Animation) and animation.n_frames == 7 and animation.fps == 25
    assert np.allclose(animation.parameter("jawOpen"), [0, 0, 0.2, 0.4, 0.6, 0.8, 1.0])
    assert tool.message.startswith("Recorded 7 frames")
    tool.save_path.value = str(tmp_path / "take1")
    tool.save_button.click()
    assert tool.error == "", tool.error
    names = sorted(p.name for p in (tmp_path / "take1").iterdir())
    assert names == ["puppet.csv", "puppet.glb", "puppet.json", "puppet.npz"]
    assert np.allclose(Animation.load(tmp_path / "take1" / "puppet").x, animation.x)
    assert load_gltf_rig(tmp_path / "take1" / "puppet.glb").names == tuple(rig.names)


def test_with_a_webcam_frames_and_meshes_each_keep_their_own_back_pressure(rig):
    """Each frame is acknowledged first and posed; a mesh goes once the page has the last one, always
    the newest; the page hears which frame each mesh it has came from."""
    from test_backpressure import FakePage

    webcam = Webcam()
    page = Page(webcam)
    tool = PuppetTool(rig, source=webcam, pipeline=StandInPipeline(rig, neutral_frames=0))
    meshes = FakePage(tool.viewport)
    tool.start_button.click()
    assert webcam.running and "Asking the browser" in tool.message
    page.started()
    page.frame(frame_image(1), encoding="rgba")
    assert page.replies == [{"type": "ack", "session": "page-1", "id": 0}] and len(meshes.inbox) == 1
    page.frame(frame_image(2), encoding="rgba")
    page.frame(frame_image(3), encoding="rgba")           # the page still draws frame 0's mesh
    assert [r["id"] for r in page.replies] == [0, 1, 2] and len(meshes.inbox) == 1
    assert tool.frames_posed == 3 and webcam.frames_received == 3
    meshes.apply()                                        # frame 0's mesh drawn: frame 2's goes (1's never)
    tool.viewport.flush()                                 # (the throttle's timer: no event loop here)
    assert page.replies[-1] == {"type": "shown", "session": "page-1", "id": 0} and len(meshes.inbox) == 1
    meshes.apply()
    assert page.replies[-1] == {"type": "shown", "session": "page-1", "id": 2}
    assert np.allclose(tool.viewport.vertices, rig.deform(tool._shown))
    page.frame(frame_image(4), encoding="rgba", stats={"shown": 2, "mesh_median": 61.5, "mesh_p95": 80.0})
    assert webcam.frames_shown == 2 and webcam.mesh_latency_median == 61.5 and webcam.mesh_latency_p95 == 80.0
    tool._update_readout(force=True)
    assert "capture to screen <b>62</b> ms" in tool.readout.value
    tool.stop_button.click()
    assert not webcam.running and tool.message.startswith("Stopped: 4 frame(s) received")
    assert "capture to screen median 62 ms" in tool.message


def test_a_frame_the_pipeline_refuses_is_a_sentence_and_the_camera_goes_on(rig):
    webcam = Webcam()
    page = Page(webcam)
    pipeline = StandInPipeline(rig, neutral_frames=0)
    tool = PuppetTool(rig, source=webcam, pipeline=pipeline)

    def refuse(image):
        raise InputError("image must be at least 32 x 32 pixels, got 16 x 16")

    pipeline.push = refuse
    webcam.start()
    page.started()
    page.frame(frame_image(1))
    assert tool.error == "image must be at least 32 x 32 pixels, got 16 x 16" and page.replies[-1]["id"] == 0
    assert tool.frames_posed == 0 and webcam.running


def test_set_neutral_goes_to_the_pipeline(rig):
    pipeline = StandInPipeline(rig)
    tool = PuppetTool(rig, source=ClipSource(clip([0, 0])), pipeline=pipeline)
    tool.neutral_button.click()
    assert pipeline.neutrals == 1 and "neutral face" in tool.message


@pytest.mark.parametrize("kwargs, expected", [
    ({"rig": "face"}, "rig must be a Rig"),
    ({"source": object()}, "source must have on_frame"),
    ({"pipeline": object()}, "pipeline must have push"),
    ({"fps": 0}, "fps \\(frames per second\\) must lie in \\(0, inf\\]"),
])
def test_bad_arguments_are_refused_in_a_sentence(rig, kwargs, expected):
    arguments = {"rig": rig, "source": ClipSource(clip([0, 0])), "pipeline": StandInPipeline(rig), **kwargs}
    with pytest.raises(ValueError, match=expected):
        PuppetTool(**arguments)


@pytest.mark.data
def test_the_real_pipeline_follows_a_grid_clip_on_ict(ict15, tmp_path):
    """The ICT face (15 shapes) driven by a GRID clip at 320x240: every frame posed after the neutral,
    the jaw moving, the mouth a feature that can be held."""
    from sketchrig_nb.datasets import grid_path

    folder = grid_path()
    if folder is None or not (folder / "bbaf2n.mpg").is_file():
        pytest.skip("SKETCHRIG_DATA has no grid/bbaf2n.mpg")
    source = ClipSource(folder / "bbaf2n.mpg", size=(320, 240))
    tool = PuppetTool(ict15, source=source, width=240, height=240)
    assert "jawOpen" in [ict15.names[k] for k in tool.features["mouth"]]
    tool.record_button.value = True
    source.run(realtime=False)
    tool.record_button.value = False
    jaw = tool.recorded.parameter("jawOpen")
    assert tool.live_status == "posed" and tool.frames_posed == len(source.frames)
    assert np.ptp(jaw[30:]) > 0.1, jaw
    (tmp_path / "figures.json").write_text(json.dumps({"pose_rate": tool.pose_rate}))


def test_the_pages_echo_of_a_slider_is_not_taken_for_a_hold(rig):
    tool = PuppetTool(rig, source=ClipSource(clip([0, 0])), pipeline=StandInPipeline(rig, neutral_frames=0))
    tool._on_frame(clip([102])[0], 0, 0.0)
    tool._update_readout(force=True)                   # the sliders now show jawOpen 0.4
    tool._on_frame(clip([204])[0], 1, 0.04)            # the live pose moves on (0.8), the sliders not yet
    slider = tool.slider_panel.sliders[0]
    slider.value = slider.value + slider.step / 4       # the page snaps 0.4 to its step and sends it back
    assert tool.held == []
