"""The Voila server ``sketchrig demo`` runs: local Host headers only, and a token to open the page.

Voila 0.5 answers any ``Host`` header (it sets ``allow_remote_access``), so a
page of another site that a DNS name rebinds to 127.0.0.1 could load the
demo, read its kernel id and drive its widgets; and without a token any
local user can do the same. :class:`DemoVoila` closes both doors:

- every request whose ``Host`` is not ``127.0.0.1``, ``localhost`` or
  ``[::1]`` (any port) is refused with 403 before any handler runs
  (:class:`ForeignHost`, the first routing rule), static files included;
  jupyter_server's own Host check is switched back on as well;
- the token (``SKETCHRIG_DEMO_TOKEN`` in the environment, never on the
  command line, where ``ps`` shows it to every user) is required by
  jupyter_server's identity provider on the page, the kernel API and the
  websocket: the URL ``sketchrig demo`` prints carries it once, and the
  browser keeps a login cookie after that.

Run as ``python -m sketchrig_nb.demo_app.server NOTEBOOK [voila options]``.
"""
from __future__ import annotations

import html
import os
import re
import tempfile
import threading
import webbrowser
from pathlib import Path

from tornado import web
from tornado.routing import Matcher, Rule
from traitlets import default
from voila.app import Voila

__all__ = ["DemoVoila", "TOKEN_VARIABLE", "is_local_host", "main"]

#: The environment variable holding the demo's token.
TOKEN_VARIABLE = "SKETCHRIG_DEMO_TOKEN"
#: Host headers the demo answers: the loopback names, with or without a port.
_LOCAL_HOST = re.compile(r"^(127\.0\.0\.1|localhost|\[::1\])(:\d{1,5})?$", re.IGNORECASE)


def is_local_host(host: str) -> bool:
    """Whether a ``Host`` header names this machine's loopback (``127.0.0.1``, ``localhost``, ``[::1]``)."""
    return bool(_LOCAL_HOST.match(host or ""))


class ForeignHost(Matcher):
    """Matches the requests whose ``Host`` header is not a loopback name (:func:`is_local_host`)."""

    def match(self, request):
        return None if is_local_host(request.host) else {}


class RefuseForeignHost(web.RequestHandler):
    """403 for every method: the demo answers only on this machine's loopback names."""

    def prepare(self):
        self.set_status(403)
        self.finish("403: this demo answers only for Host 127.0.0.1, localhost or [::1]\n")


class DemoVoila(Voila):
    """Voila with the demo's Host check and token (module docstring)."""

    @default("token")
    def _token_from_environment(self):
        return os.environ.get(TOKEN_VARIABLE) or None

    def init_settings(self):
        settings = super().init_settings()
        settings.update(allow_remote_access=False, local_hostnames=["localhost"])
        return settings

    def init_handlers(self):
        return [Rule(ForeignHost(), RefuseForeignHost), *super().init_handlers()]

    def launch_browser(self):
        """Open the page with its token (Voila's own opens it without, which shows a login page).

        The browser is given a private file that redirects to the URL, as
        Jupyter does, so the token is not on the browser's command line.
        """
        try:
            browser = webbrowser.get(self.browser or None)
        except webbrowser.Error as error:
            self.log.warning("No web browser found: %s.", error)
            return
        url = f"{self.connection_url}?token={self.token}" if self.token else self.connection_url
        handle, path = tempfile.mkstemp(suffix=".html")              # 0600: only we can read it
        with open(handle, "w", encoding="utf-8") as stream:
            stream.write(f'<meta http-equiv="refresh" content="0; url={html.escape(url)}">\n')
        threading.Thread(target=browser.open, args=(Path(path).as_uri(),),
                         kwargs={"new": self.webbrowser_open_new}, daemon=True).start()


main = DemoVoila.launch_instance

if __name__ == "__main__":
    main()
