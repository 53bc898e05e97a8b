"""Evaluation: the paper's metrics and more, batched over environments, and its reports."""

from pedsimkit.eval.metrics import EpisodeRecord, MetricSummary, summarize
from pedsimkit.eval.runner import EVAL_SCENARIOS, EvalScenario, evaluate, resolve_policy, resolve_scenario
from pedsimkit.eval.training_monitor import open_training_monitor

__all__ = [
    "EVAL_SCENARIOS",
    "EpisodeRecord",
    "EvalScenario",
    "MetricSummary",
    "evaluate",
    "open_training_monitor",
    "resolve_policy",
    "resolve_scenario",
    "summarize",
]
