"""Compare calibrations with each other and with references (files, motion capture, truth)."""
