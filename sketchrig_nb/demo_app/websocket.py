"""A kernel websocket that sends each message at once (TCP_NODELAY), for live tools.

jupyter_server (2.x) and Voila (0.5) leave Nagle's algorithm on for the
kernel's websocket. A kernel answers a message with several small ones in a
row (the ``busy`` status, the comm's reply, the ``idle`` status); with Nagle
on, each one after the first waits until the browser acknowledges the first,
and browsers delay a bare TCP acknowledgement (Linux's delayed ACK). A live
tool then waits that long for every reply, several times its own work, and a
camera loses frames to it (the site's Benchmarks page, *Live*, has the
figures). Tornado documents the remedy: ``WebSocketHandler.set_nodelay(True)``
once the connection is up.

Both servers take the class as configuration, so no code is patched:

- Voila: ``--Voila.kernel_websocket_connection_class=sketchrig_nb.demo_app.websocket.NoDelayWebsocketConnection``
  (``sketchrig demo`` passes it);
- JupyterLab 4 and Notebook 7:
  ``--ServerApp.kernel_websocket_connection_class=sketchrig_nb.demo_app.websocket.NoDelayWebsocketConnection``.
"""
from __future__ import annotations

from jupyter_server.services.kernels.connection.channels import ZMQChannelsWebsocketConnection

__all__ = ["NoDelayWebsocketConnection", "CLASS_NAME"]

#: The import name both servers' option takes.
CLASS_NAME = "sketchrig_nb.demo_app.websocket.NoDelayWebsocketConnection"


class NoDelayWebsocketConnection(ZMQChannelsWebsocketConnection):
    """jupyter_server's kernel websocket connection with Nagle's algorithm off (see the module)."""

    def connect(self):
        """Turn off Nagle's algorithm on the open websocket, then connect as usual."""
        self.websocket_handler.set_nodelay(True)
        return super().connect()
