"""Express calibrated taxels in the link frame: through a prior, the link's CAD mesh, or known
camera poses; every anchor says which it is and how well it fitted."""

from skincal.anchor.result import AnchorResult

__all__ = ["AnchorResult"]
