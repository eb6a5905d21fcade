"""Which WebGL renderer the page draws with, read in the page and reported to the kernel.

Under software WebGL (SwiftShader, llvmpipe) every frame costs the CPU the
kernel needs too: the viewport then turns antialiasing off and sends fewer
live meshes. The renderer's name is only known in the page
(``WEBGL_debug_renderer_info``), and ipywidgets, pythreejs and ipycanvas
offer no way to run a script there short of a custom widget with its own
front-end extension to build and ship. So :class:`RendererProbe` uses what an
``HTML`` widget allows: its value is set as ``innerHTML``, where an image
that fails to load runs its ``onerror`` handler, once per view. The handler
opens a throw-away WebGL context, reads the renderer's name and types it
into a hidden ``Text`` widget, whose ``input`` event syncs it to the kernel
like a person's typing.
"""
from __future__ import annotations

import html
import re
import uuid

import ipywidgets as widgets
import traitlets

__all__ = ["RendererProbe", "is_software_renderer", "software_name"]

#: Renderer names of CPU implementations of WebGL (Chromium's SwiftShader, Mesa's llvmpipe and softpipe,
#: Windows' WARP), matched case-insensitively.
SOFTWARE_RENDERERS = re.compile(r"swiftshader|llvmpipe|softpipe|software|basic render|warp", re.IGNORECASE)

# Runs in the page with `this` the <img>; its data-reply names the class of the Text widget to type into.
_PROBE_JS = """
(function (img) {
  var name = '';
  try {
    var gl = document.createElement('canvas').getContext('webgl');
    if (!gl) { name = 'no WebGL'; } else {
      var info = gl.getExtension('WEBGL_debug_renderer_info');
      name = String(gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
      var lose = gl.getExtension('WEBGL_lose_context');
      if (lose) { lose.loseContext(); }
    }
  } catch (error) { name = 'unknown (' + error + ')'; }
  var tries = 0;
  (function reply() {
    var input = document.querySelector('.' + img.dataset.reply + ' input');
    if (!input) { if (tries++ < 300) { setTimeout(reply, 100); } return; }
    input.value = name;
    input.dispatchEvent(new Event('input', {bubbles: true}));
  })();
})(this);
"""


def is_software_renderer(name: str) -> bool:
    """Whether a WebGL renderer name (``UNMASKED_RENDERER_WEBGL``) is a CPU implementation."""
    return bool(SOFTWARE_RENDERERS.search(name or ""))


def software_name(name: str) -> str:
    """The CPU implementation a renderer name mentions ('SwiftShader' in Chromium's long ANGLE name), or ''."""
    found = SOFTWARE_RENDERERS.search(name or "")
    return found.group(0) if found else ""


class RendererProbe(widgets.Box):
    """A zero-size widget that reports the page's WebGL renderer name.

    Attributes
    ----------
    renderer : str
        The name as the page reports it ('' until a page has shown the probe).
    software : bool
        Whether that renderer draws on the CPU (see :func:`is_software_renderer`).
    """

    renderer = traitlets.Unicode("")
    software = traitlets.Bool(False)

    def __init__(self, layout=None, **kwargs):
        reply = f"sketchrig-gl-{uuid.uuid4().hex[:12]}"
        image = (f'<img alt="" src="data:," data-reply="{reply}" style="display:none" '
                 f'onerror="{html.escape(" ".join(_PROBE_JS.split()), quote=True)}">')
        self._reply = widgets.Text(continuous_update=True, layout=widgets.Layout(width="0px", height="0px",
                                                                                  visibility="hidden"))
        self._reply.add_class(reply)
        self._reply.observe(self._on_reply, names="value")
        hidden = widgets.Layout(width="0px", height="0px", overflow="hidden")
        layout = layout or widgets.Layout(width="0px", height="0px")
        layout.overflow = "hidden"
        super().__init__([widgets.HTML(image, layout=hidden), self._reply], layout=layout, **kwargs)

    def _on_reply(self, change):
        self.software = is_software_renderer(change["new"])
        self.renderer = change["new"]

    def report(self, name: str) -> None:
        """Take ``name`` as the page's report (scripts and tests without a page)."""
        self._reply.value = name
