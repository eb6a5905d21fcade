"""The kernel manager ``sketchrig demo`` gives Voila: at most ``max_kernels`` kernels.

Voila starts one kernel per page load (about 400 MB with the demo face).
Closing a page normally ends its kernel (Voila's page sends a shutdown
beacon on ``beforeunload``), but a page that never sends it (a crashed or
killed tab, a browser that skips the handler) or a bare HTTP GET, which runs
the notebook without ever connecting, leaves one behind until the idle
culler (``--MappingKernelManager.cull_idle_timeout``) gets to it. Between
culls, reloading one tab again and again could still fill the memory; the
cap makes that impossible.
"""
from __future__ import annotations

from jupyter_core.utils import ensure_async
from jupyter_server.services.kernels.kernelmanager import AsyncMappingKernelManager
from traitlets import Integer

__all__ = ["DemoKernelManager"]


class DemoKernelManager(AsyncMappingKernelManager):
    """A mapping kernel manager that shuts the least recently used kernel down to start one beyond the cap.

    Kernels without a page connected go first (the leftovers of closed
    pages and bare GETs), oldest activity first; only when every kernel has
    a page does the least recently active page lose its kernel (its page
    then says the kernel is gone, and a reload brings a fresh one).
    """

    max_kernels = Integer(4, config=True, help="Most kernels kept at once (0: no limit).")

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
