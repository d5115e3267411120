"""The ``skincal`` command."""
