"""Opt-in pytest plug-in: the ``behavior_conformance`` fixture and its command-line options.

Enable it in your ``conftest.py``::

    pytest_plugins = ["pedsimkit.testing.pytest_plugin"]

then::

    def test_hurry(behavior_conformance):
        report = behavior_conformance(Hurry, {"speed_factor": 0.8})
        assert report.result("goal_arrival").passed

The fixture is a function ``behavior_conformance(behavior_cls, params=None, **kwargs) ->
ConformanceReport``; ``kwargs`` are those of :func:`~pedsimkit.testing.check_behavior` (``scenes``,
``steps``, ``seed``, ``dt``, ``time_budget``, ``atol``, ``installed``, ``goal_arrival``) and win over
the options. A failure is reported as one readable ``pytest.fail`` (no traceback into the kit).
Options: ``--conformance-steps``, ``--conformance-seed``, ``--conformance-time-budget`` (seconds;
0, the default, leaves the opt-in time check off).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import pytest

from pedsimkit.core.behavior import Behavior
from pedsimkit.testing.conformance import ConformanceError, ConformanceReport, check_behavior

__all__ = ["behavior_conformance", "pytest_addoption"]


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("pedsimkit", "pedsimkit behaviour conformance")
    group.addoption("--conformance-steps", type=int, default=30, help="world steps per conformance run")
    group.addoption("--conformance-seed", type=int, default=0, help="seed of the conformance scenes")
    group.addoption(
        "--conformance-time-budget",
        type=float,
        default=0.0,
        help="seconds allowed per compute_velocities call (median); 0 (default): not checked",
    )


@pytest.fixture
def behavior_conformance(request: pytest.FixtureRequest) -> Callable[..., ConformanceReport]:
    """A function ``(behavior_cls, params=None, **check_behavior_kwargs) -> ConformanceReport``.

    Defaults for ``steps``, ``seed`` and ``time_budget`` come from the command-line options; every
    other argument has :func:`~pedsimkit.testing.check_behavior`'s default.
    """
    config = request.config
    budget = float(config.getoption("--conformance-time-budget"))
    defaults: dict[str, Any] = {
        "steps": int(config.getoption("--conformance-steps")),
        "seed": int(config.getoption("--conformance-seed")),
        "time_budget": budget if budget > 0 else None,
    }

    def run(behavior_cls: type[Behavior], params: Mapping[str, Any] | None = None, **kwargs: Any) -> ConformanceReport:
        try:
            return check_behavior(behavior_cls, params, **{**defaults, **kwargs})
        except ConformanceError as exc:
            pytest.fail(str(exc), pytrace=False)

    return run
