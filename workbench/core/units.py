"""Unit conversions at the boundary between the thesis's units and SI."""

from typing import Final

#: 1 g m^2 in kg m^2.
G_M2: Final = 1e-3
#: 1 cm in m.
CM: Final = 1e-2
#: 1 inch in m.
INCH: Final = 0.0254
#: Standard gravity used throughout, m/s^2 (the thesis's G in wrist.h).
GRAVITY: Final = 9.81
