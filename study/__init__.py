"""The study of Peng, Wang and Han (2019): closed loop, analyses, harness, report, command line.

It uses :mod:`solvers` for the governor problem; :mod:`solvers` never imports it.
"""
