"""What the two tools share: the message line, error capture, help text, autosave.

An error raised by the core while handling a pointer event is shown to the
person as the core's own sentence (those are written for novices); anything
unexpected also leaves its traceback in the tool's ``Output``. Tools make
every change by computing the new state first and assigning it last, so a
failure part way leaves what the user made untouched.
"""
from __future__ import annotations

import html
import json
import traceback
from contextlib import contextmanager
from pathlib import Path

import ipywidgets as widgets
import traitlets

from .._validation import InputError
from ..io import atomic_write

__all__ = ["ToolBase", "write_json"]

#: Errors that describe the user's input, shown as their sentence without a traceback: every
#: input check in the package raises an InputError, so any other exception (a KeyError or an
#: IndexError included) is a bug and keeps its traceback. (io's FileFormatError, a corrupt
#: file, is an InputError too.)
USER_ERRORS = (InputError,)


def write_json(path, document) -> None:
    """Write a JSON document atomically (temporary file, then rename)."""
    text = json.dumps(document, indent=1, allow_nan=False).encode()
    atomic_write(Path(path), lambda stream: stream.write(text))


class ToolBase(widgets.VBox):
    """A VBox with a help line, a message line, a busy flag and an error trap.

    Attributes
    ----------
    message : str
        The last status or error sentence shown to the user.
    error : str
        The last error sentence ('' after a success).
    busy : bool
        True while a solve runs (the page shows a spinner).
    """

    message = traitlets.Unicode("")
    error = traitlets.Unicode("")
    busy = traitlets.Bool(False)

    def _build_status(self):
        # A fixed height: help text that changes length with the mode must not move the view
        # under the pointer (strokes would land off where they were drawn).
        self.help = widgets.HTML(layout=widgets.Layout(margin="0 0 2px 0", height="2.8em", overflow="hidden"))
        self.status = widgets.HTML(layout=widgets.Layout(min_height="1.6em"))
        self.busy_indicator = widgets.HTML("", layout=widgets.Layout(width="110px"))
        self.output = widgets.Output(layout=widgets.Layout(max_height="160px", overflow="auto"))

    @traitlets.observe("message", "error")
    def _show_message(self, change):
        if self.error:
            text = f'<span style="color:#b00020">&#9888; {html.escape(self.error)}</span>'
        else:
            text = f'<span style="color:#333">{html.escape(self.message)}</span>'
        self.status.value = text

    @traitlets.observe("busy")
    def _show_busy(self, change):
        self.busy_indicator.value = (
            '<span style="color:#1f4fe0"><i class="fa fa-spinner fa-spin"></i> posing&hellip;</span>'
            if change["new"] else "")

    def say(self, text: str) -> None:
        """Show a status sentence and clear any error."""
        self.error = ""
        self.message = text

    def fail(self, error: BaseException) -> None:
        """Show an error as a sentence; unexpected ones also leave a traceback in ``output``."""
        text = str(error) or type(error).__name__
        if not isinstance(error, USER_ERRORS):
            text = f"{type(error).__name__}: {text}"
            # append_stderr works with or without a kernel (``with output:`` needs one).
            self.output.append_stderr("".join(traceback.format_exception(type(error), error, error.__traceback__)))
        self.error = text

    @contextmanager
    def guarded(self, busy: bool = False):
        """Run a pointer-event handler: errors go to the message line, never to the comm."""
        if busy:
            self.busy = True
        try:
            yield
        except Exception as error:  # noqa: BLE001 - every failure is shown, none is raised
            self.fail(error)
        finally:
            if busy:
                self.busy = False
