"""Files shipped with the package (the demo part's layout)."""
