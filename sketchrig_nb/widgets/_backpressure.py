"""Back-pressure for geometry pushes: at most one mesh in flight, matched to the page's acknowledgements.

pythreejs reports each array the page applied by syncing the attribute's
``version`` back. A :class:`~sketchrig_nb.widgets.viewport.Viewport` sends
the next mesh only once the page has the last one (or after
``ack_timeout``), so a slow browser (software GL, big meshes) gets fewer,
never stale, updates instead of a growing queue.

The bookkeeping is shared by two threads under JupyterLab 4 and Notebook 7:
they send comm messages over a kernel subshell (their "commsOverSubshells"
setting, one subshell per comm target by default) and ipykernel 7 handles
a subshell on its own thread, while timers and other replies run on the
main one. A page's report could then be handled between a push's message
and its count: taken for a report beyond what was sent, it re-based the
versions one push too high, and the viewport waited ever after for an
acknowledgement already received (every push then went on the 0.5 s
timeout). Two pushes could also write the position trait at once and both
messages carry the second mesh. Every push (the throttle) and every report
are therefore handled under one lock, ``_geometry_lock``.
"""
from __future__ import annotations

__all__ = ["GeometryBackPressure"]


class GeometryBackPressure:
    """Mixin of :class:`~sketchrig_nb.widgets.viewport.Viewport`: counting pushes sent and applied.

    The viewport sets ``sent``, ``applied``, ``acks``, ``ack_timeout``,
    ``_version_base``, ``_last_version``, ``_sent_at``, ``_geometry_lock``
    (a ``threading.RLock``) and its throttled ``_push`` (holding that lock)
    before observing the position attribute.
    """

    def _on_position_sent(self, change):
        # The array trait compares values (np.array_equal): positions equal
        # to the last ones notify nothing and send nothing, so the page has
        # nothing to acknowledge. Counting every push instead (a pose that
        # did not move the mesh, a paused Player frame) left one
        # acknowledgement missing for good: each later push then waited out
        # the whole ack_timeout, about 2 updates a second. Counted here, a
        # push is in flight only when a message really went. This runs as the
        # message is sent, before any acknowledgement can be handled.
        self.sent += 1
        self._sent_at = self._push.clock()

    def _geometry_gate(self) -> float:
        """Seconds until the next push may go: 0 once the browser acknowledged the last one."""
        if self._sent_at is None:
            return 0.0
        return max(0.0, self._sent_at + self.ack_timeout - self._push.clock())

    @property
    def in_flight(self) -> int:
        """Position arrays sent that the page has not yet reported applied."""
        return self.sent - self.applied

    def _on_geometry_ack(self, change):
        # three.js bumps an attribute's version once per array applied and
        # pythreejs syncs it back; ipywidgets keeps one update in flight per
        # model, so several applies may come back as one report of the latest
        # version. We therefore never count reports: ``version - base`` is the
        # number of the last push the page applied, and the gate opens when
        # that is the latest push sent. The base is set when a page starts
        # reporting, and a page that starts reporting loaded the latest state,
        # so it has everything sent so far. That is the case for the first
        # report, for a report lower than the one before (the notebook was
        # reloaded, or a second page opened: its three.js counter starts
        # again near 1; matching it to the old base would leave every later
        # push waiting for the timeout), and for one beyond what was sent
        # (the page's start-up bumps, which are not pushes). Each of these
        # errs towards sending the next mesh at once, never towards a stall.
        with self._geometry_lock:  # never between a push's message and its count (see the module)
            version = int(change["new"])
            restarted = self._last_version is not None and version < self._last_version
            self._last_version = version
            if self._version_base is None or restarted or version - self._version_base > self.sent:
                self._version_base = version - self.sent
            self.applied = max(self.applied, version - self._version_base)
            self.acks += 1
            if self.in_flight <= 0:
                self._sent_at = None
                self._push.release()
        # Outside the lock: a listener may push (and take other locks) from this thread.
        self._dispatch("ready")

    def geometry_wait(self) -> float:
        """Seconds before the browser will take new geometry (0: now); see ``on_stroke(..., "ready")``."""
        return max(self._geometry_gate(), self._push._wait())

    @property
    def pushes(self) -> int:
        """How many geometry pushes were sent (for tests and benchmarks)."""
        return self._push.calls
