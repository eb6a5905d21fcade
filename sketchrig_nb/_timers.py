"""Timers on an asyncio loop that any thread may cancel (the kernel's loop, a comm's thread)."""
from __future__ import annotations

import asyncio

__all__ = ["cancel_timer"]


def cancel_timer(handle, loop) -> None:
    """Cancel an asyncio timer ``handle`` of ``loop`` from any thread.

    A timer set from another thread's loop is cancelled on that loop:
    asyncio's handles are not thread-safe. A closed loop runs nothing more.
    """
    try:
        running = asyncio.get_running_loop()
    except RuntimeError:
        running = None
    if running is loop:
        handle.cancel()
    elif not loop.is_closed():
        loop.call_soon_threadsafe(handle.cancel)
