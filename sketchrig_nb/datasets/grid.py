"""Hand-placed feature curves for the GRID corpus clip the video tests use (CC BY 4.0 corpus, Cooke et al. 2006)."""
from __future__ import annotations

#: Feature curves (pixels) on frame 0 of GRID's ``id2_vcd_swwp2s.mpg``, placed by
#: hand and checked by looking at frame 0 with the curves drawn at 6x
#: (tests/test_video.py writes that picture to artifacts/). The subject's
#: left (_L) is on the image's right. There is no offline face detector here.
GRID_FRAME0_CURVES = {
    "brow_R": [(139, 146.5), (146, 144), (153, 143), (160, 143.5), (167, 145.5)],
    "brow_L": [(193, 145.5), (200, 143.5), (207, 143), (214, 144), (222, 146.5)],
    "upper_lid_R": [(142.5, 155), (148, 152.5), (153, 151.7), (159, 152.3), (164, 154)],
    "lower_lid_R": [(143, 156.5), (148, 158.5), (153, 159.2), (159, 158.5), (164, 156.5)],
    "upper_lid_L": [(192, 154), (197, 152), (201.7, 151.3), (207, 152), (213, 154)],
    "lower_lid_L": [(192.5, 156.5), (197, 159), (201.7, 159.7), (207, 159), (212.5, 156.5)],
    "outer_upper_lip": [(155.8, 211.7), (161.7, 208.3), (167, 206.5), (173.3, 205.8), (180, 206.5),
                        (185, 208.3), (191.7, 215)],
    "outer_lower_lip": [(155.8, 211.7), (161.7, 220), (167, 223.3), (173.3, 224.6), (180, 223.6),
                        (186.7, 220), (191.7, 215)],
    "inner_upper_lip": [(158, 212), (161.7, 211.7), (167, 211), (173.3, 210.8), (180, 211.3), (185, 212.5),
                        (189, 214)],
    "inner_lower_lip": [(158, 212.5), (161.7, 214.5), (167, 217), (173.3, 218.3), (180, 218), (185, 216.5),
                        (189, 214.5)],
}
