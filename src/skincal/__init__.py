"""skincal: calibrate artificial robot skin from RGB-D images.

See docs/conventions in the README: metres, radians, ``T_a_b`` maps frame ``b`` into ``a``.
"""

__version__ = "0.1.0"
