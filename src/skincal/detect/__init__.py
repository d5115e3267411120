"""Taxel detection in RGB-D images: colour/depth gates, the thesis's classifier networks run as
one dense pass, peaks with sub-pixel centres, and the tools to train them.

``torch`` is imported only by the modules that need it (networks, dense, training, detector).
"""
