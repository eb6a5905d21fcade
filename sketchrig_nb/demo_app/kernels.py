"""The kernel manager ``sketchrig demo`` gives Voila: at most ``max_kernels`` kernels.

Voila starts one kernel per page load (about 400 MB with the demo face).
Voila 0.5's page sends a shutdown beacon on ``beforeunload``, but the server
refuses it: the notebook page never sets the ``_xsrf`` cookie the POST must
carry ("403 POST /voila/api/shutdown/...: '_xsrf' argument missing",
voila-dashboards/voila#1458, open). So this manager ends a kernel itself
``orphan_grace`` seconds after the last page connected to it has gone
(its websocket closed: a closed, reloaded, crashed or killed tab alike),
unless a page has reconnected meanwhile. A bare HTTP GET, which runs the
notebook without ever connecting, leaves a kernel that the idle culler
(``--MappingKernelManager.cull_idle_timeout``) ends; between culls, loading
the page again and again could still fill the memory, and the cap
``max_kernels`` makes that impossible.
"""
from __future__ import annotations

import asyncio

from jupyter_core.utils import ensure_async
from jupyter_server.services.kernels.kernelmanager import AsyncMappingKernelManager
from tornado import web
from traitlets import Float, Integer

__all__ = ["DemoKernelManager"]


class DemoKernelManager(AsyncMappingKernelManager):
    """A mapping kernel manager that shuts the least recently used kernel down to start one beyond the cap.

    Kernels without a page connected go first (the leftovers of closed
    pages and bare GETs), oldest activity first; only when every kernel has
    a page does the least recently active page lose its kernel (its page
    then says the kernel is gone, and a reload brings a fresh one).
    """

    max_kernels = Integer(4, config=True, help="Most kernels kept at once (0: no limit).")
    orphan_grace = Float(5.0, config=True, help="Seconds after its last page disconnected that a kernel is shut "
                                               "down, unless a page reconnected (0: leave it to the culler).")

    def notify_disconnect(self, kernel_id):
        """A page's websocket closed: once no page is left, end the kernel after ``orphan_grace`` seconds."""
        super().notify_disconnect(kernel_id)
        if self.orphan_grace > 0 and self._kernel_connections.get(kernel_id) == 0:
            # On the server's event loop (the websocket's close runs there); the wait lets a
            # page whose connection dropped for a moment reconnect and keep its kernel.
            asyncio.get_running_loop().call_later(
                self.orphan_grace, lambda: asyncio.ensure_future(self._end_if_orphaned(kernel_id)))

    async def _end_if_orphaned(self, kernel_id):
        if kernel_id in self and self._kernel_connections.get(kernel_id, 0) == 0:
            self.log.info("Shutting down kernel %s: no page has been connected to it for %g s", kernel_id,
                          self.orphan_grace)
            try:
                await ensure_async(self.shutdown_kernel(kernel_id))
            except (KeyError, web.HTTPError):
                pass                      # the culler or the cap ended it first

    async def start_kernel(self, *args, **kwargs):
        kernel_id = kwargs.get("kernel_id")
        if kernel_id is None or kernel_id not in self:
            await self._make_room()
        return await super().start_kernel(*args, **kwargs)

    async def _make_room(self):
        while self.max_kernels > 0 and len(self) >= self.max_kernels:
            victim = min(self.list_kernel_ids(), key=self._eviction_order)
            connections = self._kernel_connections.get(victim, 0)
            self.log.warning("%d kernels running, the most this demo keeps (--max-kernels): shutting down %s "
                             "(%d pages connected), the least recently used", len(self), victim, connections)
            await ensure_async(self.shutdown_kernel(victim))

    def _eviction_order(self, kernel_id):
        kernel = self._kernels[kernel_id]
        connected = self._kernel_connections.get(kernel_id, 0) > 0
        last = getattr(kernel, "last_activity", None)
        return connected, last.timestamp() if last is not None else 0.0
