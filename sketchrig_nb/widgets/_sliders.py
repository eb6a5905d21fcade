"""The rig's parameters as sliders, the moved ones highlighted, listed and shown first.

A pose that leaves a shape at 1.00 out of sight in a scroll box hides a bad
pose; so every parameter away from rest is tinted, named in a line above
the sliders (largest change first) and, after any change but a drag of that
slider (moving it under the pointer would lose the drag), moved to the top in
the same order. "Away from rest" means by more than :data:`DISPLAY_THRESHOLD`
of the slider's range: a shape listed as "0.00" has not visibly moved.
"""
from __future__ import annotations

import ipywidgets as widgets
import numpy as np

__all__ = ["ParameterSliders", "MOVED_CLASS", "DISPLAY_THRESHOLD"]

#: A parameter counts as moved when it is this share of its range from rest: half the last digit shown.
DISPLAY_THRESHOLD = 0.005

MOVED_CLASS = "sketchrig-moved"
_MOVED_STYLE = (f"<style>.{MOVED_CLASS} {{ background: #e8eefc; border-radius: 3px; }} "
                f".{MOVED_CLASS} .widget-label {{ color: #1f4fe0; }}</style>")  # not bold: it would truncate names


class ParameterSliders(widgets.VBox):
    """One FloatSlider per rig parameter, in a scroll box ``height`` pixels high.

    Parameters
    ----------
    rig : Rig
        Names, bounds and rest pose of the sliders.
    height : int
        Pixels of the scroll box.
    on_change : callable
        ``on_change(k, value)`` when a person moves slider ``k``; not called
        for values set by :meth:`show`, nor for the page's echo of them.
    """

    def __init__(self, rig, height: int, on_change):
        self.names, self.rest = tuple(rig.names), np.asarray(rig.rest, dtype=np.float64)
        self._on_change = on_change
        self._updating = False
        self._values = self.rest.copy()  # what show() last set: the page's echo of it is not a person's move
        #: True while a person drags a slider: the order then stays put.
        self.dragging = False
        self.sliders = [self._slider(k, *(float(v) for v in rig.bounds[k])) for k in range(len(self.names))]
        self.steps = np.array([slider.step for slider in self.sliders])
        self.spans = np.array([slider.max - slider.min for slider in self.sliders])
        self.summary = widgets.HTML(layout=widgets.Layout(width="300px", min_height="1.6em"))
        self.box = widgets.VBox(self.sliders, layout=widgets.Layout(height=f"{height}px", overflow="auto",
                                                                    width="325px", flex="0 0 auto"))
        self._moved = np.zeros(len(self.sliders), dtype=bool)
        super().__init__([widgets.HTML(_MOVED_STYLE, layout=widgets.Layout(height="0px")), self.summary, self.box],
                         layout=widgets.Layout(flex="0 0 auto"))

    def _slider(self, k, low, high):
        slider = widgets.FloatSlider(
            value=float(self.rest[k]), min=low, max=high, step=(high - low) / 500 or 0.01,
            description=self.names[k], readout_format=".2f", continuous_update=True,
            style={"description_width": "118px"}, layout=widgets.Layout(width="305px"),
        )
        slider.observe(lambda change: self._moved_by_hand(k, change["new"]), names="value")
        return slider

    def _moved_by_hand(self, k, value):
        # The page's slider snaps a value show() set to its step and sends it back: within half a
        # step of what was set, that is no person's move.
        if self._updating or abs(value - self._values[k]) <= self.steps[k] / 2 + 1e-12:
            return
        self._values[k] = value
        self._on_change(k, value)

    def moved(self, x) -> np.ndarray:
        """(d,) bool: the parameters of pose ``x`` away from rest by more than the display threshold."""
        return self.departure(x) > DISPLAY_THRESHOLD

    def departure(self, x) -> np.ndarray:
        """(d,) float: how far each parameter of ``x`` is from rest, as a share of its slider's range."""
        return np.abs(np.asarray(x, dtype=np.float64) - self.rest) / np.maximum(self.spans, 1e-12)

    def moved_order(self, x) -> np.ndarray:
        """Indices of the moved parameters of ``x``, the largest departure from rest first."""
        departure = self.departure(x)
        moved = np.flatnonzero(departure > DISPLAY_THRESHOLD)
        return moved[np.argsort(-departure[moved], kind="stable")]

    def show(self, x) -> None:
        """Set every slider to pose ``x`` (d,) and show which ones moved."""
        self._updating = True
        self._values = np.array(x, dtype=np.float64)
        try:
            for slider, value in zip(self.sliders, x):
                if slider.value != value:
                    slider.value = float(value)
        finally:
            self._updating = False
        moved, order = self.moved(x), self.moved_order(x)
        for slider, now, before in zip(self.sliders, moved, self._moved):
            if now and not before:
                slider.add_class(MOVED_CLASS)
            elif before and not now:
                slider.remove_class(MOVED_CLASS)
        self._moved = moved
        names = [f"{self.names[k]} {x[k]:.2f}" for k in order]
        self.summary.value = (f'<div style="line-height:1.3;color:#1f4fe0"><b>{len(names)} moved:</b> '
                              f'{", ".join(names)}</div>' if names else
                              '<div style="line-height:1.3;color:#666">All shapes at rest.</div>')
        if not self.dragging:
            children = [self.sliders[k] for k in order] + [self.sliders[k] for k in np.flatnonzero(~moved)]
            if tuple(children) != tuple(self.box.children):
                self.box.children = children
