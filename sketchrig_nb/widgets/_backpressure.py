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

Holding it in the acknowledgement's observer was not enough: the report
itself must be applied under it. ipywidgets applies a page's update in
``Widget.set_state`` inside traitlets' ``hold_trait_notifications()``
(traitlets 5.15), which sets ``self.notify_change = hold`` on the attribute
*object* (a function caching each change) and emits the cache only when it
ends. A push on the other thread at that moment looks ``notify_change`` up on
the same object and gets the report's cache: the change of ``array`` is
cached instead of sent, so the push returns having sent nothing and counted
nothing; the report's thread then sends that message and counts it, outside
the lock, after the push has let go of it. When the push fetched the cache
just before the report emitted it, the change is added after the emission
(the page never gets that mesh: it keeps showing an older one) or during it
(``RuntimeError: dictionary changed size during iteration`` out of the
report's ``set_state``). So the viewport's attributes apply the page's
reports through :meth:`GeometryBackPressure._apply_page_state`, under the
lock (``viewport._GeometryAttribute``), and every write of their arrays holds
it; the "ready" listeners, which may take other locks (a tool's throttle
whose call pushes), still run after it is released.
"""
from __future__ import annotations

__all__ = ["GeometryBackPressure"]


class GeometryBackPressure:
    """Mixin of :class:`~sketchrig_nb.widgets.viewport.Viewport`: counting pushes sent and applied.

    The viewport sets ``sent``, ``applied``, ``acks``, ``ack_timeout``,
    ``_version_base``, ``_last_version``, ``_sent_at``, ``_sent_tag``, ``_geometry_lock``
    (a ``threading.RLock``), ``_page_update`` (a ``threading.local``) and
    its throttled ``_push`` (holding that lock) before observing the
    position attribute, whose page updates go through
    :meth:`_apply_page_state`.
    """

    def _apply_page_state(self, set_state, sync_data):
        """Apply a page's update of a geometry attribute (``set_state(sync_data)``, ipywidgets') under the lock.

        Never while a push writes the arrays (see the module): the update's
        ``hold_trait_notifications`` would catch the push's change. The
        "ready" its acknowledgement calls for (:meth:`_on_geometry_ack`) is
        dispatched once the lock is released.
        """
        local = self._page_update  # per thread: a report on one thread defers only its own "ready"
        ready, shown = False, None
        try:
            with self._geometry_lock:
                local.depth = getattr(local, "depth", 0) + 1
                try:
                    set_state(sync_data)
                finally:
                    local.depth -= 1
                    ready = local.depth == 0 and getattr(local, "ready", False)
                    if ready:
                        local.ready, shown, local.shown = False, getattr(local, "shown", None), None
        finally:
            # Even when set_state raised after the acknowledgement was counted (another observer
            # failing): the viewport is ready for the next mesh, and its listeners are told.
            if ready:
                self._announce(shown)

    def _announce(self, shown):
        """Tell the listeners the page has the last mesh: "shown" with its tag (if it had one), then "ready"."""
        if shown is not None:
            self._dispatch("shown", shown)
        self._dispatch("ready")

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
            shown = None
            if self.in_flight <= 0:
                # Taken before the release below sends the next mesh (and its tag).
                shown, self._sent_tag = self._sent_tag, None
                self._sent_at = None
                self._push.release()
        # Outside the lock: a listener may push (and take other locks) from this thread.
        # A report applied by _apply_page_state holds the lock here: it dispatches after.
        if getattr(self._page_update, "depth", 0):
            self._page_update.ready = True
            if shown is not None:
                self._page_update.shown = shown
            return
        self._announce(shown)

    def geometry_wait(self) -> float:
        """Seconds before the browser will take new geometry (0: now); see ``on_stroke(..., "ready")``."""
        return max(self._geometry_gate(), self._push._wait())

    @property
    def pushes(self) -> int:
        """How many geometry pushes were sent (for tests and benchmarks)."""
        return self._push.calls
