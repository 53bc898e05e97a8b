"""Fit a behaviour plug-in's parameters to recorded crowds (``pedsimkit calibrate``, docs/realism.md).

The optimiser is optuna's TPE sampler: the objective (one realism run on the training scenes) is a
noisy black box of a few seconds, over a mixed space (floats, ints, log-scaled lengths) of 2-10
parameters, and optuna's storages let several worker processes or machines share one study: a
journal file (``--study fit.journal``, :class:`optuna.storages.JournalStorage` over a
:class:`~optuna.storages.journal.JournalFileBackend`, safe for processes on one file system) or a
database URL (``--storage sqlite:///fit.db``). A study is resumable: a worker that starts on an
existing study continues it until it holds ``trials`` finished trials.

The search space is the plug-in's pydantic ``Params``: every ``float`` / ``int`` field named (or
all of them), bounded by the field's constraints (``gt``/``ge``/``lt``/``le``); an open end becomes
4x the default above (default / 4 below, for a positive default), and ``bounds`` overrides either.
The first trial of a new study is the plug-in's defaults, so the fit is never worse than them on
the training scenes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from annotated_types import Ge, Gt, Le, Lt
from pydantic import BaseModel

from pedsimkit._atomic import atomic_write_text
from pedsimkit.core.plugins import get_registry
from pedsimkit.errors import ConfigError
from pedsimkit.eval._realism_tracks import SceneTracks
from pedsimkit.eval.realism import METRICS, BehaviorScore, RealismConfig, realism

__all__ = [
    "CalibrationResult",
    "ParamRange",
    "calibrate",
    "objective_value",
    "open_study",
    "search_space",
    "write_parameter_file",
]

_OPEN_END_FACTOR = 4.0


@dataclass(frozen=True)
class ParamRange:
    """One dimension of the search: a ``Params`` field and its bounds."""

    name: str
    low: float
    high: float
    integer: bool
    log: bool
    default: float


def _constraints(info: Any) -> tuple[float | None, float | None, bool, bool]:
    """(lower, upper, lower strict, upper strict) of a pydantic field."""
    low = high = None
    low_strict = high_strict = False
    for m in info.metadata:
        if isinstance(m, Gt):
            low, low_strict = float(m.gt), True  # type: ignore[arg-type]  # numeric bounds: annotated_types types them as protocols
        elif isinstance(m, Ge):
            low = float(m.ge)  # type: ignore[arg-type]  # as above
        elif isinstance(m, Lt):
            high, high_strict = float(m.lt), True  # type: ignore[arg-type]  # as above
        elif isinstance(m, Le):
            high = float(m.le)  # type: ignore[arg-type]  # as above
    return low, high, low_strict, high_strict


def search_space(
    params_model: type[BaseModel],
    names: Sequence[str] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    *,
    behavior: str = "",
) -> list[ParamRange]:
    """The search dimensions of ``params_model``'s numeric fields ``names`` (None: all of them).

    Raises:
        ConfigError: a name that is not a numeric field, or bounds with low >= high / outside the
            field's constraints (the message names the field).
    """
    bounds = dict(bounds or {})
    fields = params_model.model_fields
    numeric = [n for n, f in fields.items() if f.annotation in (float, int) and isinstance(f.default, int | float)]
    chosen = list(names) if names else numeric
    unknown = [n for n in [*chosen, *bounds] if n not in numeric]
    if unknown:
        raise ConfigError(
            f"calibrate {behavior}: {unknown[0]!r} is not a numeric parameter; numeric parameters: {', '.join(numeric)}"
        )
    out: list[ParamRange] = []
    for name in chosen:
        info = fields[name]
        default = float(info.default)
        low, high, low_strict, high_strict = _constraints(info)
        integer = info.annotation is int
        lo = low if low is not None else (default / _OPEN_END_FACTOR if default > 0 else default - 1.0)
        hi = high if high is not None else (max(default * _OPEN_END_FACTOR, default + 1.0))
        if low_strict:
            lo = max(lo, low + 1e-3 if low is not None else lo, default / _OPEN_END_FACTOR if default > 0 else lo)
        if high_strict:
            hi = hi - 1e-6
        if name in bounds:
            lo, hi = (float(v) for v in bounds[name])
            if (low is not None and (lo < low or (low_strict and lo <= low))) or (
                high is not None and (hi > high or (high_strict and hi >= high))
            ):
                raise ConfigError(f"bounds.{name}: {lo:g}:{hi:g} leaves the field's range ({low}, {high})")
        if not lo < hi:
            raise ConfigError(f"bounds.{name}: need LOW < HIGH, got {lo:g}:{hi:g}")
        log = lo > 0 and hi / lo >= 10.0 and not integer
        out.append(ParamRange(name, lo, hi, integer, log, default))
    if not out:
        raise ConfigError(f"calibrate {behavior}: the plug-in has no numeric parameters to fit")
    return out


def objective_value(metric: str, score: BehaviorScore, recorded_overlap: float) -> float:
    """The number to minimise for ``metric``: the metric itself, or its distance to the ideal.

    ``time_ratio`` and ``path_ratio``: ``|value - 1|``; ``arrival``: ``1 - value``; ``overlap``:
    distance to the recording's own rate; the rest (ADE, FDE, W1 distances): the value.
    """
    if metric not in METRICS:
        raise ConfigError(f"metric: unknown metric {metric!r}; known: {', '.join(METRICS)}")
    value = score.metrics[metric].value
    if not math.isfinite(value):
        return math.inf
    if metric in ("time_ratio", "path_ratio"):
        return abs(value - 1.0)
    if metric == "arrival":
        return 1.0 - value
    if metric == "overlap":
        return abs(value - recorded_overlap)
    return value


def open_study(study: str | Path | None, storage: str | None, name: str, seed: int) -> Any:
    """Create or load the optuna study ``name`` (journal file ``study`` or database URL ``storage``).

    The sampler is TPE seeded with ``seed`` plus the number of trials the study already holds, so
    that a resumed or second worker does not repeat the first one's proposals.
    """
    # optuna is large: it loads only when a study runs
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    if (study is None) == (storage is None):
        raise ConfigError("study: give exactly one of study (a journal file) or storage (a database URL)")
    if study is not None:
        path = Path(study)
        if not path.parent.resolve().is_dir():
            raise ConfigError(f"study: the directory {path.parent} of {path} does not exist")
        backend: Any = JournalStorage(JournalFileBackend(str(path)))
    else:
        backend = storage
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        existing = optuna.load_study(study_name=name, storage=backend)
        done = len(existing.trials)
    except KeyError:
        done = 0
    sampler = optuna.samplers.TPESampler(seed=seed + done, n_startup_trials=8, multivariate=True)
    return optuna.create_study(
        study_name=name, storage=backend, sampler=sampler, direction="minimize", load_if_exists=True
    )


@dataclass
class CalibrationResult:
    """What a calibration found and measured.

    Attributes:
        behavior: the plug-in fitted.
        metric: the metric minimised.
        params: the best parameters (only the fitted ones).
        space: the search dimensions.
        trials: finished trials in the study.
        best_value: the objective of the best trial (training scenes, ``max_tracks`` subsample).
        evaluation: per split (``"train"``, ``"test"``) and strategy (``"fitted"``, ``"default"``,
            ``"constant-velocity"``), every metric as ``{"value", "low", "high", "n"}``.
        seconds: wall time of this worker, s.
        train_tracks: tracks per training scene during the search (None: all).
    """

    behavior: str
    metric: str
    params: dict[str, Any]
    space: list[ParamRange]
    trials: int
    best_value: float
    evaluation: dict[str, dict[str, dict[str, dict[str, float | int]]]]
    seconds: float
    train_tracks: int | None = None


def _suggest(trial: Any, space: Sequence[ParamRange]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for r in space:
        if r.integer:
            out[r.name] = trial.suggest_int(r.name, math.ceil(r.low), math.floor(r.high))
        else:
            out[r.name] = trial.suggest_float(r.name, r.low, r.high, log=r.log)
    return out


def calibrate(
    behavior: str,
    train: Mapping[str, SceneTracks],
    test: Mapping[str, SceneTracks],
    *,
    study: str | Path | None = None,
    storage: str | None = None,
    study_name: str | None = None,
    trials: int = 40,
    metric: str = "ade",
    names: Sequence[str] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    fixed: Mapping[str, Any] | None = None,
    config: RealismConfig | None = None,
    train_tracks: int | None = 60,
    seed: int = 0,
    evaluate: bool = True,
    progress: Any = None,
) -> CalibrationResult:
    """Run this worker's share of a study, then evaluate its best parameters on ``train`` and ``test``.

    Args:
        trials: finished trials the study should hold; this worker stops when it does.
        metric: realism metric to minimise (:func:`objective_value`), pooled over ``train``.
        names / bounds: the search space (:func:`search_space`); ``fixed`` parameters are set
            without being searched.
        config: realism settings of every run; ``train_tracks`` caps the tracks per training scene
            during the search (evenly spaced; None: all), the final evaluation uses every track.
        evaluate: score the best parameters, the defaults and constant-velocity on both splits.
        progress: called as ``progress(trial_number, value, params)`` after each trial.
    """
    # optuna is large: it loads only when a study runs
    from optuna.study import MaxTrialsCallback
    from optuna.trial import TrialState

    t0 = time.perf_counter()
    info = get_registry().info("behavior", behavior)
    space = search_space(info.cls.Params, names, bounds, behavior=behavior)
    config = config or RealismConfig()
    fixed = dict(fixed or {})
    if metric not in METRICS:
        raise ConfigError(f"metric: unknown metric {metric!r}; known: {', '.join(METRICS)}")
    search_config = config.model_copy(update={"max_tracks": train_tracks, "bootstrap": 0})
    name = study_name or f"{behavior}-{metric}"
    handle = open_study(study, storage, name, seed)
    if not handle.trials:
        handle.enqueue_trial({r.name: (int(r.default) if r.integer else r.default) for r in space})

    def objective(trial: Any) -> float:
        params = {**fixed, **_suggest(trial, space)}
        result = realism(train, [behavior], search_config, {behavior: params}, references=False)
        recorded = result.recorded["all" if len(train) > 1 else next(iter(train))]
        value = objective_value(metric, result.score(behavior), recorded["overlap"].value)
        if progress is not None:
            progress(trial.number, value, params)
        return value

    finished = (TrialState.COMPLETE,)
    remaining = trials - sum(t.state in finished for t in handle.trials)
    if remaining > 0:
        handle.optimize(objective, callbacks=[MaxTrialsCallback(trials, states=finished)], n_trials=remaining)
    complete = [t for t in handle.trials if t.state == TrialState.COMPLETE and t.value is not None]
    if not complete:
        raise ConfigError(f"study {name!r}: no finished trial yet")
    best = min(complete, key=lambda t: (t.value, t.number))
    best_params = {**fixed, **best.params}
    evaluation: dict[str, dict[str, dict[str, dict[str, float | int]]]] = {}
    if evaluate:
        eval_config = config.model_copy(update={"max_tracks": None})
        for split, scenes in (("train", train), ("test", test)):
            if not scenes:
                continue
            result = realism(scenes, [behavior], eval_config, {behavior: best_params}, references=False)
            default = realism(scenes, [behavior, "constant-velocity"], eval_config, {}, references=False)
            evaluation[split] = {
                "fitted": {k: v.as_dict() for k, v in result.score(behavior).metrics.items()},
                "default": {k: v.as_dict() for k, v in default.score(behavior).metrics.items()},
                "constant-velocity": {k: v.as_dict() for k, v in default.score("constant-velocity").metrics.items()},
            }
    return CalibrationResult(
        behavior,
        metric,
        best_params,
        space,
        len(complete),
        float(best.value),
        evaluation,
        time.perf_counter() - t0,
        train_tracks,
    )


def _plain(value: Any) -> Any:
    if isinstance(value, float):
        return round(value, 6) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return _plain(value.item())
    return value


def write_parameter_file(
    result: CalibrationResult, path: str | Path, *, train: Sequence[str], test: Sequence[str], config: RealismConfig
) -> Path:
    """Write ``result`` as a parameter file (:mod:`pedsimkit.core.presets`) with its provenance."""
    body = {
        "behavior": result.behavior,
        "params": _plain(result.params),
        "fit": {
            "optimiser": "optuna TPE (multivariate), first trial = defaults",
            "metric": result.metric,
            "trials": result.trials,
            "best_value": _plain(result.best_value),
            "train_tracks": result.train_tracks,
            "train": list(train),
            "test": list(test),
            "space": {r.name: [_plain(r.low), _plain(r.high)] + (["log"] if r.log else []) for r in result.space},
            "realism": _plain(config.model_dump()),
            "evaluation": _plain(result.evaluation),
        },
    }
    header = (
        f"# {result.behavior} parameters fitted by `pedsimkit calibrate` to minimise {result.metric} on "
        f"{' + '.join(train)}\n# use as behavior {result.behavior}@{Path(path).name} or --params {Path(path).name}\n"
    )
    return atomic_write_text(path, header + yaml.safe_dump(body, sort_keys=False, width=100))
