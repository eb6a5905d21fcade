"""The viewport's geometry back-pressure against a fake page, without a browser.

The fake page sees exactly the messages ipywidgets would put on the wire
(it replaces the position attribute's ``_send``) and answers like pythreejs
2.4: three.js bumps the attribute's ``version`` once per array applied, and
the page syncs the version back, sometimes several applies in one report.
Each test loses an acknowledgement the way a real page does and checks that
the next update goes out at once instead of after ``ack_timeout``.
"""
from __future__ import annotations

import json
import threading

import numpy as np
import pytest
from browser_app.app import build, sheet_face

from sketchrig_nb.widgets import Viewport


class FakeClock:
    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


class FakePage:
    """A page holding the viewport's position attribute: applies what was sent, reports versions.

    Parameters
    ----------
    viewport : Viewport
    """

    def __init__(self, viewport):
        self.position = viewport.geometry.attributes["position"]
        self.inbox = []
        self.position._send = self._receive
        self.connect()

    def _receive(self, msg, buffers=None):
        if msg.get("method") == "update" and "array" in msg.get("state", {}):
            self.inbox.append(msg)

    def connect(self):
        """A page (re)loads: it builds the attribute from the latest state and reports its version.

        pythreejs's start-up leaves three.js's counter at 1 or 2 (two
        ``needsUpdate`` bumps), whatever happened in the kernel before.
        """
        self.inbox.clear()
        self.version = 2
        self.position.version = self.version

    def apply(self, report=True):
        """Apply every array received; report the last version in one message (as ipywidgets coalesces)."""
        self.version += len(self.inbox)
        self.inbox.clear()
        if report:
            self.position.version = self.version


@pytest.fixture
def setup():
    rig = sheet_face(15)
    viewport = Viewport(rig.rest_vertices, rig.faces, width=160, height=120, fps=1e9)
    clock = FakeClock()
    viewport._push.clock = clock
    page = FakePage(viewport)
    assert viewport.in_flight == 0 and viewport.geometry_wait() < 1e-6
    return rig, viewport, page, clock


def pose(rig, value):
    return rig.deform(np.array([value, 0.0, 0.0]))


def test_an_unchanged_mesh_sends_nothing_and_waits_for_nothing(setup):
    rig, viewport, page, clock = setup
    viewport.set_vertices(pose(rig, 0.1))
    page.apply()
    assert viewport.in_flight == 0
    # The same positions again (a solve that did not move the mesh, a paused
    # player): the trait compares values, no message goes, no ack will come.
    clock.now += 0.01
    before = viewport.pushes
    viewport.set_vertices(pose(rig, 0.1))
    assert viewport.pushes == before + 1 and page.inbox == []
    assert viewport.in_flight == 0 and viewport.geometry_wait() < 1e-6
    clock.now += 0.01
    before = viewport.pushes
    viewport.set_vertices(pose(rig, 0.2))
    assert viewport.pushes == before + 1, "the next mesh waited for an acknowledgement that cannot come"
    assert len(page.inbox) == 1


def test_acknowledgements_coalesced_into_one_report_release_the_gate(setup):
    rig, viewport, page, clock = setup
    viewport.set_vertices(pose(rig, 0.1))
    clock.now += viewport.ack_timeout + 0.01  # the page is slow: a second push goes on the timeout
    viewport.set_vertices(pose(rig, 0.2))
    assert viewport.in_flight == 2 and len(page.inbox) == 2
    page.apply()  # both applied, one report carrying the latest version
    assert viewport.in_flight == 0 and viewport.geometry_wait() < 1e-6
    clock.now += 0.01
    viewport.set_vertices(pose(rig, 0.3))
    assert len(page.inbox) == 1


def test_a_reloaded_page_is_not_matched_to_the_old_versions(setup):
    rig, viewport, page, clock = setup
    for step in range(1, 6):  # the old page applied five meshes: its counter reached 7
        viewport.set_vertices(pose(rig, step / 10))
        page.apply()
        clock.now += 0.01
    assert page.version == 7 and viewport.in_flight == 0
    page.connect()  # reload: the new page starts at version 2 with the latest mesh
    viewport.set_vertices(pose(rig, 0.9))
    assert len(page.inbox) == 1
    page.apply()
    assert viewport.in_flight == 0, "the new page's acknowledgement was taken for an old one"
    clock.now += 0.01
    viewport.set_vertices(pose(rig, 0.8))
    assert len(page.inbox) == 1, "the update after a reload waited for the timeout"


def test_a_lost_report_costs_at_most_the_timeout(setup):
    rig, viewport, page, clock = setup
    viewport.set_vertices(pose(rig, 0.1))
    page.apply(report=False)  # applied, but the report never comes
    clock.now += 0.01
    viewport.set_vertices(pose(rig, 0.2))
    assert page.inbox == [] and viewport._push.pending  # held back while we cannot know
    clock.now += viewport.ack_timeout + 0.01
    viewport.set_vertices(pose(rig, 0.3))
    assert len(page.inbox) == 1
    page.apply()  # the next report covers both: nothing is left in flight
    assert viewport.in_flight == 0


class OtherThreadPage(FakePage):
    """A page whose reports are handled on another kernel thread, as under JupyterLab 4 and Notebook 7.

    Their comm messages go over a kernel subshell, and ipykernel 7 runs a
    subshell on its own thread. The page answers a push at once, and its
    report gets the CPU while the pushing thread is still inside the push
    (after the message went, before the rest of the push has run): the
    report thread is given ``head_start`` seconds before the push goes on.
    """

    head_start = 0.2

    def __init__(self, viewport):
        self.threads = []
        super().__init__(viewport)

    def _receive(self, msg, buffers=None):
        super()._receive(msg, buffers)
        if self.inbox:
            self.version += len(self.inbox)
            self.inbox.clear()
            version = self.version
            # ipywidgets hands the page's update to set_state, on the subshell's thread.
            thread = threading.Thread(target=self.position.set_state, args=({"version": version},))
            thread.start()
            self.threads.append(thread)
            thread.join(self.head_start)

    def settle(self):
        for thread in self.threads:
            thread.join(10)
        assert not any(thread.is_alive() for thread in self.threads), "a report never got handled"


def test_a_report_handled_on_another_thread_during_the_push_is_not_lost(setup):
    rig, viewport, _, clock = setup
    page = OtherThreadPage(viewport)
    assert viewport.in_flight == 0
    for step in range(1, 5):
        viewport.set_vertices(pose(rig, step / 10))
        page.settle()
        # Handled before the push was counted, the report looked like one beyond what was
        # sent: the versions were re-based one push too high, and this stayed 1 for good.
        assert viewport.sent == step and viewport.applied == step, (viewport.sent, viewport.applied)
        assert viewport.in_flight == 0 and viewport.geometry_wait() < 1e-6
        clock.now += 0.01
    before = viewport.pushes
    viewport.set_vertices(pose(rig, 0.9))
    assert viewport.pushes == before + 1, "the next mesh waited for an acknowledgement already received"
    page.settle()
    assert viewport.in_flight == 0


class ReportDuringPush:
    """A page's report applied on thread "report" while thread "push" pushes a mesh, in a forced order.

    ipywidgets applies the report in ``set_state`` inside traitlets'
    ``hold_trait_notifications``, which replaces the attribute's
    ``notify_change`` with a cache until it ends. ``when`` picks where the
    push's change of ``array`` meets that cache:

    - ``"inside"``: the whole push runs while the report is being applied
      (paused in ``from_json``, which set_state calls inside the hold);
    - ``"at_the_end"``: the push has fetched ``notify_change`` (the cache)
      when the report is applied to its end, and delivers its change after
      (paused while the change's Bunch is built, between the two).

    Each pause waits for the other thread at most ``patience`` seconds: a
    viewport that serialises the two never lets the other thread get there.
    """

    patience = 0.5

    def __init__(self, viewport, monkeypatch, when):
        self.viewport = viewport
        self.position = position = viewport.geometry.attributes["position"]
        self.messages, self.errors = [], []
        position._send = self._send
        self.in_report, self.pushed, self.fetched, self.reported = (threading.Event() for _ in range(4))

        def from_json(value, widget):  # set_state's conversion of each value, inside the hold
            self.in_report.set()
            (self.pushed if when == "inside" else self.fetched).wait(self.patience)
            return value

        monkeypatch.setattr(position, "_trait_from_json", from_json)
        if when == "at_the_end":
            import traitlets.traitlets as trait_module

            reported, fetched = self.reported, self.fetched

            class Change(trait_module.Bunch):
                # HasTraits._notify_trait runs ``self.notify_change(Bunch(...))``: the method is
                # fetched before the change is built.
                def __init__(self, *args, **kwargs):
                    if threading.current_thread().name == "push" and kwargs.get("owner") is position \
                            and kwargs.get("name") == "array":
                        fetched.set()
                        reported.wait(ReportDuringPush.patience)
                    super().__init__(*args, **kwargs)

            monkeypatch.setattr(trait_module, "Bunch", Change)

    def _send(self, msg, buffers=None):
        if msg.get("method") == "update" and "array" in msg.get("state", {}):
            self.messages.append(threading.current_thread().name)

    def _guarded(self, function):
        def run():
            try:
                function()
            except Exception as error:  # noqa: BLE001 - the test reports it
                self.errors.append(repr(error))
        return run

    def run(self, version, push):
        def report():
            self.position.set_state({"version": version})  # as ipykernel's comm handler does
            self.reported.set()

        def pushing():
            self.in_report.wait(10)
            push()
            self.pushed.set()

        threads = [threading.Thread(target=self._guarded(report), name="report"),
                   threading.Thread(target=self._guarded(pushing), name="push")]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(20)
        assert not any(thread.is_alive() for thread in threads), "the report and the push deadlocked"


@pytest.mark.parametrize("when", ["inside", "at_the_end"])
def test_a_push_while_a_report_is_applied_sends_its_own_message(setup, monkeypatch, when):
    rig, viewport, page, clock = setup
    viewport.set_vertices(pose(rig, 0.1))
    assert viewport.sent == 1
    race = ReportDuringPush(viewport, monkeypatch, when)
    # The page applied that mesh (version 2 -> 3) and reports it on the subshell's thread while
    # the main thread pushes the final pose with flush=True (as a committed pose does).
    race.run(3, lambda: viewport.set_vertices(pose(rig, 0.2), flush=True))
    assert race.errors == []  # "at_the_end" raised "dictionary changed size during iteration"
    # "inside": the push's change was caught in the report's cache and sent from the report's
    # thread after the push returned; "at_the_end": it went into the cache after it was emitted,
    # and the page never got the mesh.
    assert race.messages == ["push"], race.messages
    assert viewport.sent == 2 and viewport.applied == 1 and viewport.in_flight == 1
    assert viewport._last_version == 3


def test_ready_listeners_of_a_report_run_after_the_geometry_lock_is_released(setup):
    rig, viewport, page, clock = setup
    held = []
    # A listener may take a lock whose holder pushes (a tool's live throttle): it must not run
    # under the geometry lock, or the two threads would each wait for the other's lock.
    viewport.on_stroke(lambda: held.append(viewport._geometry_lock._is_owned()), "ready")
    viewport.set_vertices(pose(rig, 0.1))
    page.inbox.clear()
    viewport.geometry.attributes["position"].set_state({"version": 3})  # the page's report, as the comm applies it
    assert held == [False] and viewport.in_flight == 0


def test_the_state_file_ends_with_the_latest_state_when_two_threads_write_it(tmp_path, older_then_newer):
    # The browser tests read the kernel through this file. A state taken on one thread
    # (a stroke's end: busy off, the last mesh in flight) and written after the other thread
    # wrote a newer one (the page's acknowledgement: nothing in flight) left the older one in
    # the file for good, and the test waited for an acknowledgement the kernel had counted.
    path = tmp_path / "state.json"
    tool = build(width=160, height=120, state_path=path, face="sheet")
    older_then_newer(tool, tool.recorder.write)
    assert json.loads(path.read_text())["taken_by"] == "newer", "an older state was written last"


def test_an_orbit_reported_while_the_kernel_sets_the_camera_is_not_dropped(monkeypatch):
    # The page's orbit reports may be applied on a subshell's thread while set_camera writes the camera on
    # the main one; set_camera tells its own writes from the page's by a flag, so a report applied meanwhile
    # was dropped and the kernel kept a camera the page no longer showed.
    from sketchrig_nb import datasets
    rig = sheet_face()
    viewport = Viewport(rig.rest_vertices, rig.faces, width=160, height=120)
    viewport.mode = "view"                   # the page orbits in view mode (outside it the kernel's camera stays)
    reported = (0.3, 0.2, 4.0)
    writing, reported_done = threading.Event(), threading.Event()
    hold_sync = viewport.three_camera.hold_sync

    class Paused:
        def __enter__(self):
            self.inner = hold_sync()
            self.inner.__enter__()
            writing.set()
            reported_done.wait(0.5)      # the page reports meanwhile, unless its report waits for set_camera

        def __exit__(self, *exc):
            return self.inner.__exit__(*exc)

    monkeypatch.setattr(viewport.three_camera, "hold_sync", Paused)

    def page():
        writing.wait(10)
        viewport.three_camera.set_state({"position": list(reported)})
        reported_done.set()

    threads = [threading.Thread(target=viewport.set_camera, args=(datasets.demo_camera(160, 120),)),
               threading.Thread(target=page)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(20)
    # The page reports in its frame, the world moved by -viewport.origin (the camera's target).
    assert np.allclose(viewport.camera.position, np.add(reported, viewport.origin)), "the page's orbit was dropped"
    assert np.allclose(viewport.three_camera.position, reported)


def test_shown_reports_the_tag_of_the_positions_the_page_applied_and_skips_replaced_ones(setup):
    rig, viewport, page, clock = setup
    shown = []
    viewport.on_stroke(shown.append, "shown")
    viewport.set_vertices(pose(rig, 0.1), tag=1)          # goes at once
    viewport.set_vertices(pose(rig, 0.2), tag=2)          # waits for the page...
    viewport.set_vertices(pose(rig, 0.3), tag=3)          # ...and is replaced before it went
    assert len(page.inbox) == 1 and shown == []
    clock.now += 0.01
    page.apply()                                          # 1 applied: 3, the newest, goes
    assert shown == [1] and len(page.inbox) == 1
    page.apply()
    assert shown == [1, 3]
    clock.now += 1.0
    viewport.set_vertices(pose(rig, 0.4))                 # untagged: nobody asked to hear of it
    page.apply()
    viewport.set_vertices(pose(rig, 0.4), tag=5)          # equal positions send nothing: nothing to show
    assert shown == [1, 3] and page.inbox == []


def test_shown_of_a_report_applied_by_the_comm_comes_after_the_lock_and_before_ready(setup):
    rig, viewport, page, clock = setup
    events = []
    viewport.on_stroke(lambda tag: events.append(("shown", tag, viewport._geometry_lock._is_owned())), "shown")
    viewport.on_stroke(lambda: events.append(("ready", None, viewport._geometry_lock._is_owned())), "ready")
    viewport.set_vertices(pose(rig, 0.1), tag="frame 7")
    page.inbox.clear()
    viewport.geometry.attributes["position"].set_state({"version": 3})
    assert events == [("shown", "frame 7", False), ("ready", None, False)]
