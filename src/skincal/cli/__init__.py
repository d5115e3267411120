"""The ``skincal`` command: ``app`` parses, calls ``skincal.pipeline``, prints and exits;
``options`` declares each command's options once, a long command's as one dataclass."""
