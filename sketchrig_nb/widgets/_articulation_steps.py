"""The articulation tool's steps (paper §3.2, Figure 4): their names, what each says, and its options."""
from __future__ import annotations

__all__ = ["MODES", "INTERPOLATIONS", "WEIGHT_DISPLAYS", "LIGHT_TINT", "HELP", "NEXT_STROKE", "OPTION_TIPS",
           "OPTIONS_HELP", "OPEN_LASSO_PX"]

MODES = ("general", "specific", "reference", "target", "view")
INTERPOLATIONS = ("auto", "linear", "rotation")
WEIGHT_DISPLAYS = ("light", "paper", "off")
#: How strongly weight 1 tints the skin towards blue in the light display (0..1).
LIGHT_TINT = 0.45

HELP = {
    "general": "<b>1. General lasso</b>: draw a loop around everything this deformer may move. "
               "<i>The camera is locked until the specific lasso is drawn.</i>",
    "specific": "<b>2. Specific lasso</b>: draw a loop inside the first one, around the part that moves fully. "
                "The blue tint shows the weights (1 deep blue, 0 none). <i>Camera locked.</i>",
    "reference": "<b>3. Reference curve</b>: the green curve was estimated from your selection. Keep it with "
                 "<b>Use estimated curve</b>, or draw your own along the feature.",
    "target": "<b>4. Target</b>: draw where the green curve should go (from any view). Preview with the α slider, "
              "choose the interpolation, then <b>Add to rig</b>.",
    "view": "<b>View</b>: drag to orbit, scroll to zoom, right-drag to pan (not between the two lassos).",
}

#: What the next stroke will become, shown before it is drawn (colour, text).
NEXT_STROKE = {
    "general": ("#d01b8a", "step 1, the general lasso (a loop)"),
    "specific": ("#d01b8a", "step 2, the specific lasso (a loop inside the first)"),
    "reference": ("#1aa31a", "step 3, your own reference curve (green), replacing the estimated one"),
    "target": ("#1f4fe0", "step 4, the target (blue): where the green curve goes"),
    "view": ("#444444", "none: view mode moves the camera"),
}

#: Tooltips of the options (what each one does, in a newcomer's words).
OPTION_TIPS = {
    "interpolation": "How the region follows the curve: linear slides it, rotation turns it with the curve "
                     "(a lid rolling, a lip curling); auto picks rotation when the curve's ends move more than "
                     "10 px",
    "sphere": "Keep the moving vertices at their distance from a sphere, so an eyelid slides over the eyeball "
              "instead of cutting into it; none for everything else",
    "weight_display": "How the mesh shows the weights (how much each vertex moves): light, a blue tint over the "
                      "skin, deeper where it moves more; paper colours, the paper's (white outside the region, "
                      "blue where it moves fully, black where it does not); off, the plain face",
}

#: The line under the options: the same words, short.
OPTIONS_HELP = ("<b>weights</b>: how much each vertex moves, shown as a blue tint (<i>light</i>), in the paper's "
                "colours (white outside, blue 1 to black 0) or not at all (<i>off</i>). "
                "<b>follow sphere</b>: keep an eyelid on the eyeball. Hover over an option for more.")

#: A lasso whose ends are farther apart than this (pixels) was not drawn as a loop.
OPEN_LASSO_PX = 20.0
