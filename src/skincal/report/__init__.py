"""Figures and reports: matplotlib PNGs, plotly HTML (imported only where used)."""
