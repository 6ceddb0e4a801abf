"""The simulation layer: the compiled and Python loops, the python-control interconnection and
the metrics of one run.

Imports :mod:`study.model` and :mod:`study.control`; nothing of :mod:`study.experiments` or
:mod:`study.report`.
"""
