"""The study of Peng, Wang and Han (2019): closed loop, analyses, harness, report, command line.

It uses :mod:`solvers` for the governor problem; :mod:`solvers` never imports it.

>>> from study import load_scenario, simulate
>>> run = simulate(load_scenario("paper", {"simulation.duration": 2.0}), "eso")
>>> run.loop, len(run.log)
('compiled', 201)
"""

from solvers import __version__
from study.control.controllers import Controller, ControllerSetup, ControlOutput, Measurement
from study.model.scenario import Scenario, ScenarioError, load_scenario
from study.registry import (
    register_controller,
    register_guidance,
    register_path,
    register_vehicle,
)
from study.sim.interconnect import build_loop
from study.sim.results import NotARunError, RunResult, load_run
from study.sim.simulate import Run, simulate

__all__ = [
    "ControlOutput",
    "Controller",
    "ControllerSetup",
    "Measurement",
    "NotARunError",
    "Run",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "__version__",
    "build_loop",
    "load_campaign",
    "load_run",
    "load_scenario",
    "plot_run",
    "register_controller",
    "register_guidance",
    "register_path",
    "register_vehicle",
    "simulate",
]


def __getattr__(name: str):
    """``load_campaign`` and ``plot_run``, imported on first use (Dask's and matplotlib's
    modules stay unloaded for a plain ``import study``)."""
    if name == "load_campaign":
        from study.experiments.campaign import load_campaign

        return load_campaign
    if name == "plot_run":
        from study.report.runplots import plot_run

        return plot_run
    raise AttributeError(f"module 'study' has no attribute {name!r}")
