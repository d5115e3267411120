"""Identify the fused pads: group them into modules of the layout's pattern, and give every
pad its taxel id from the skinGui layout, with or without a 3D prior."""
