"""The one reach into ipycanvas internals, isolated and checked against the versions it was written for."""
from __future__ import annotations

import warnings

import ipycanvas
import ipycanvas.canvas as canvas_module

__all__ = ["forget_current_canvas", "IPYCANVAS_KNOWN", "IPYCANVAS_VERIFIED"]


#: ipycanvas versions whose private ``_CANVAS_MANAGER._current_canvas`` we know (checked with 0.13 and 0.14).
IPYCANVAS_KNOWN = ((0, 13), (0, 14))
_warned_ipycanvas = []


def forget_current_canvas() -> bool:
    """Make ipycanvas's next drawing batch start with its "switch canvas" command; True if it could.

    ipycanvas sends that command only when the target canvas changes; if
    that one message went out before the page was connected (Voila runs the
    notebook first), every later command would draw nowhere. Forgetting the
    current canvas makes each batch start with the switch, which also keeps
    several tools in one page apart. This is the one reach into ipycanvas's
    internals: it is checked against the versions we know, and on another
    version it is skipped with one warning if the attribute is gone.
    """
    manager = getattr(canvas_module, "_CANVAS_MANAGER", None)
    if manager is None or not hasattr(manager, "_current_canvas"):
        if not _warned_ipycanvas:
            _warned_ipycanvas.append(True)
            warnings.warn(f"ipycanvas {getattr(ipycanvas, '__version__', '?')} has no _CANVAS_MANAGER._current_canvas"
                          f" (known: {IPYCANVAS_KNOWN}); a page loaded after the tool was drawn may stay blank "
                          "until the next redraw", RuntimeWarning, stacklevel=3)
        return False
    manager._current_canvas = None
    return True


def _ipycanvas_version() -> tuple:
    return tuple(int(part) for part in str(ipycanvas.__version__).split(".")[:2] if part.isdigit())


#: Whether the installed ipycanvas is one :func:`forget_current_canvas` was checked with.
IPYCANVAS_VERIFIED = _ipycanvas_version() in IPYCANVAS_KNOWN
