"""The experiments layer: analyses, the solver harness, campaigns, sensitivity, claims, the
test set. Every function here returns data (dataclasses, DataFrames); rendering is
:mod:`study.report`'s.

Never imports :mod:`study.report`, :mod:`study.cli` or matplotlib.
"""
