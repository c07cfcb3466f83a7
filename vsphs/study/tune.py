"""Robust gain tuning: ``python -m vsphs tune SCENARIO --controller deso|seso|pid ...``.

What is searched: a few controller parameters (default sets per controller in
:data:`DEFAULT_SPACES`), each between bounds, in log space where the bounds span a decade or more
(gains that span decades), mapped to [0, 1] for the optimizer.

The optimizer is CMA-ES from the ``cma`` package (N. Hansen's reference implementation). Why:

* it is derivative-free and rank-based, so the penalties of rejected runs (below) and the kinks
  of M_e = max|e| do not mislead it; it adapts step sizes and correlations between gains (the
  backstepping gains k1, k2, k3 act together), which matters in 4-5 dimensions;
* it asks for a whole generation of candidates at a time: the generation is run in parallel on
  the worker pool, and since every run is a pure function of its candidate and plant sample, the
  result is the same for any number of workers (Nelder-Mead or Optuna's TPE are sequential);
* it works with small budgets (tens of evaluations per dimension), where scipy's differential
  evolution, at its usual population of 15 per dimension, would barely finish two generations.

Its random numbers come from a ``numpy.random.Generator`` seeded with ``--seed`` (CMA-ES's
``randn`` option; numpy's global generator is left alone).

Objective: an expression of the metrics of one run (``M_e``, ``sigma_e``, ``mu_e`` [deg],
``energy`` [J]), e.g. ``"M_e + 0.1*sigma_e + 1e-5*energy"``; with ``--robust N`` it is taken over
the first N plant samples of the scenario's [sweep] table (its seed), by mean or by max, instead
of the nominal plant only.

Constraints (each violation rejects the run; a candidate with a rejected run gets a penalty
above every admissible value, graded by how far it violated, so that CMA-ES still sees a slope):

* the run completes (no FMU refusal or failed step, no NaN);
* the command is saturated (|u| = u_max) during at most ``max_saturation`` of the run;
* the observer is stable: its velocity estimate x2_hat shows no sample-to-sample oscillation.
  Measured as the chatter index RMS(second difference of x2_hat) / (4 RMS(x2_hat)) over the
  metric window: 1 for a pure alternation (the mode of an unstable explicit observer step, an
  eigenvalue below -1), about (omega*Ts)^2 for a smooth estimate. The bound (0.05) separates the
  forward-Euler observer on the steep nominal friction (about 0.24 on case 2) from stable
  observers (about 0.002); it does not depend on which discretization the controller uses.
  VF-PID has no observer.
"""

from __future__ import annotations

import ast
import math
import multiprocessing
import operator
import os
import signal
import sys
import time as _time
import uuid
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, fields, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import numpy as np

from . import sweep as _sweep
from ..engine.errors import Terminated, UsageError
from ..engine.execution import SimulationError
from .metrics import metrics_of
from ..engine.results import Result
from .paper import CONTROLLERS, controller_mode, controller_name
from .scenario import Scenario

__all__ = ["Constraints", "DEFAULT_SPACES", "Objective", "Param", "RunPool", "TuneResult",
           "evaluate", "parse_bounds", "parse_space", "plot_convergence",
           "tune"]

#: the largest --budget (candidate evaluations): a million runs of the shortest tuning case
#: already take days on one core
MAX_BUDGET = 1_000_000

PENALTY = 1e6               # every rejected candidate is worse than any admissible one


# ---------------------------------------------------------------------------------------------
# the search space


@dataclass(frozen=True)
class Param:
    """One tuned parameter of the controller FMU, between ``low`` and ``high``."""

    name: str
    low: float
    high: float
    log: bool

    def to_unit(self, x: float) -> float:
        if self.log:
            return math.log(x / self.low) / math.log(self.high / self.low)
        return (x - self.low) / (self.high - self.low)

    def from_unit(self, z: float) -> float:
        z = min(max(float(z), 0.0), 1.0)
        if self.log:
            return self.low * (self.high / self.low) ** z
        return self.low + (self.high - self.low) * z


def _log_scale(low: float, high: float) -> bool:
    """Log space when the bounds are positive and span a decade or more."""
    return low > 0 and high / low >= 10.0


# Bounds: about an order of magnitude either side of the paper's settings (k1 = 80, k2 = 15,
# k3 = 30, omega = 50; KP = 3.5e4, KI = 3.5e3, KD = 500, KV = 2e3), the observer bandwidths up to
# the forward-Euler limit omega*Ts < 2 at Ts = 1 ms that the controller FMU enforces.
DEFAULT_SPACES: dict[str, tuple[Param, ...]] = {
    "deso": (Param("k1", 5.0, 2000.0, True), Param("k2", 1.0, 1000.0, True),
             Param("k3", 1.0, 1000.0, True), Param("omega1", 5.0, 1000.0, True),
             Param("omega2", 5.0, 1000.0, True)),
    "seso": (Param("k1", 5.0, 2000.0, True), Param("k2", 1.0, 1000.0, True),
             Param("k3", 1.0, 1000.0, True), Param("omega1", 5.0, 1000.0, True)),
    "pid": (Param("KP", 1e3, 1e7, True), Param("KI", 1e1, 1e8, True),
            Param("KD", 1.0, 1e4, True), Param("KV", 10.0, 1e4, True)),
}
# what else may be tuned (with --params and --bounds): the DSC filters
TUNABLE: dict[str, tuple[str, ...]] = {
    "deso": ("k1", "k2", "k3", "omega1", "omega2", "tau1", "tau2"),
    "seso": ("k1", "k2", "k3", "omega1", "tau1", "tau2"),
    "pid": ("KP", "KI", "KD", "KV"),
}


def _bare(name: str) -> str:
    name = name.strip()
    return name.split(".", 1)[1] if name.startswith("controller.") else name


def parse_bounds(items: Sequence[str] | None, controller: str) -> dict[str, tuple[float, float]]:
    """``["k1=10:500", ...]`` -> {"k1": (10.0, 500.0)}; UsageError on a bad item."""
    out: dict[str, tuple[float, float]] = {}
    allowed = TUNABLE[controller]
    for item in items or ():
        name, sep, rng = item.partition("=")
        lo_s, sep2, hi_s = rng.partition(":")
        if not sep or not sep2:
            raise UsageError(f"--bounds {item!r}: expected NAME=LOW:HIGH, e.g. k1=10:500")
        name = _bare(name)
        if name not in allowed:
            raise UsageError(f"--bounds {item!r}: {name!r} is not a tunable parameter of"
                                 f" {controller}; expected one of {', '.join(allowed)}")
        try:
            lo, hi = float(lo_s), float(hi_s)
        except ValueError:
            raise UsageError(f"--bounds {item!r}: LOW and HIGH must be numbers") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise UsageError(f"--bounds {item!r}: expected finite LOW < HIGH")
        out[name] = (lo, hi)
    return out


def parse_space(controller: str, params: str | Sequence[str] | None = None,
                bounds: Sequence[str] | None = None) -> tuple[Param, ...]:
    """The tuned parameters: ``params`` ("k1,k2,k3" or a list; default the controller's set)
    with ``bounds`` ("NAME=LO:HI") replacing the default bounds. UsageError on a name that
    is not tunable for the controller or bounds for a parameter that is not tuned."""
    controller = controller_name(controller_mode(controller))
    defaults = {p.name: p for p in DEFAULT_SPACES[controller]}
    if params is None:
        names = [p.name for p in DEFAULT_SPACES[controller]]
    else:
        raw = params.split(",") if isinstance(params, str) else list(params)
        names = [_bare(n) for n in raw if n.strip()]
        if not names:
            raise UsageError("--params: expected at least one parameter name")
        for n in names:
            if n not in TUNABLE[controller]:
                raise UsageError(f"--params: {n!r} is not a tunable parameter of"
                                     f" {controller}; expected some of"
                                     f" {', '.join(TUNABLE[controller])}")
        if len(set(names)) != len(names):
            raise UsageError(f"--params {','.join(names)}: a parameter is named twice")
    given = parse_bounds(bounds, controller)
    for n in given:
        if n not in names:
            raise UsageError(f"--bounds {n}: not among the tuned parameters"
                                 f" ({', '.join(names)})")
    out = []
    for n in names:
        if n in given:
            lo, hi = given[n]
        elif n in defaults:
            lo, hi = defaults[n].low, defaults[n].high
        else:                               # tau1, tau2: from one sample period to 20 ms
            lo, hi = 1e-3, 2e-2
        out.append(Param(n, lo, hi, _log_scale(lo, hi)))
    return tuple(out)


# ---------------------------------------------------------------------------------------------
# the objective


_NAMES = ("M_e", "sigma_e", "mu_e", "energy")
_BINOPS: dict[type, Callable[[float, float], float]] = {
    ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
    ast.Div: operator.truediv, ast.Pow: operator.pow}


@dataclass(frozen=True)
class Objective:
    """An arithmetic expression of M_e, sigma_e, mu_e (deg) and energy (J); ``abs()`` allowed."""

    text: str

    def __post_init__(self) -> None:
        try:
            tree = ast.parse(self.text, mode="eval")
        except SyntaxError as exc:
            raise UsageError(f"--objective {self.text!r}: not an expression ({exc.msg})"
                                 ) from None
        self._check(tree.body)

    def _check(self, node: ast.AST) -> None:
        if isinstance(node, ast.BinOp) and type(node.op) in _BINOPS:
            self._check(node.left)
            self._check(node.right)
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            self._check(node.operand)
        elif isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
                and not isinstance(node.value, bool):
            pass
        elif isinstance(node, ast.Name) and node.id in _NAMES:
            pass
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id == "abs" and len(node.args) == 1 and not node.keywords:
            self._check(node.args[0])
        else:
            raise UsageError(f"--objective {self.text!r}: {ast.unparse(node)!r} is not"
                                 f" allowed; use numbers, + - * / **, abs() and"
                                 f" {', '.join(_NAMES)}")

    def __call__(self, values: Mapping[str, float]) -> float:
        def ev(node: ast.AST) -> float:
            if isinstance(node, ast.BinOp):
                return _BINOPS[type(node.op)](ev(node.left), ev(node.right))
            if isinstance(node, ast.UnaryOp):
                v = ev(node.operand)
                return -v if isinstance(node.op, ast.USub) else v
            if isinstance(node, ast.Constant):
                return float(node.value)
            if isinstance(node, ast.Name):
                return float(values[node.id])
            return abs(ev(node.args[0]))     # abs(), the only call _check lets through
        try:
            return float(ev(ast.parse(self.text, mode="eval").body))
        except (ZeroDivisionError, OverflowError):
            return math.inf


# ---------------------------------------------------------------------------------------------
# one run, as the tuner sees it


@dataclass(frozen=True)
class Constraints:
    max_saturation: float = 0.02   # fraction of the run's samples with |u| = u_max
    max_chatter: float = 0.05      # observer chatter index (module docstring)


def chatter_index(x: np.ndarray) -> float:
    """RMS of the second difference over 4 RMS of the signal: 1 for (-1)^k, ~0 for smooth."""
    x = np.asarray(x, dtype=float)
    if x.size < 3:
        return 0.0
    scale = float(np.sqrt(np.mean(x * x)))
    if scale == 0.0:
        return 0.0
    return float(np.sqrt(np.mean(np.diff(x, 2) ** 2))) / (4.0 * scale)


def probe(result: Result) -> dict[str, Any]:
    """What the tuner reads from a run: the metrics, the saturated fraction of the command and
    the observer's chatter index (NaN where not applicable)."""
    m = metrics_of(result)
    out: dict[str, Any] = {"M_e": m.M_e, "sigma_e": m.sigma_e, "mu_e": m.mu_e,
                           "energy": m.energy if m.energy is not None else math.nan,
                           "completed": True, "fraction": 1.0, "error": ""}
    u_max = result.parameter("controller.u_max")
    if "controller.pump_speed_cmd" in result and u_max:
        u = np.abs(result["controller.pump_speed_cmd"])
        out["saturated"] = float(np.mean(u >= float(u_max) * (1.0 - 1e-12)))
    else:
        out["saturated"] = math.nan
    mode = result.parameter("controller.mode")
    if "controller.x2_hat" in result and mode in (1, 2):
        a, b = result.metric_window or (result.start_time, result.stop_time)
        t = result.time
        out["chatter"] = chatter_index(result["controller.x2_hat"][(t >= a - 1e-9)
                                                                  & (t <= b + 1e-9)])
    else:
        out["chatter"] = math.nan
    return out


def _failed(done_until: float | None, scenario: Scenario, error: str) -> dict[str, Any]:
    """The row of a run that stopped early (at ``done_until``, None: before the first step)."""
    span = scenario.stop_time - scenario.start_time
    done = 0.0 if done_until is None else (done_until - scenario.start_time) / span
    return {"M_e": math.nan, "sigma_e": math.nan, "mu_e": math.nan, "energy": math.nan,
            "saturated": math.nan, "chatter": math.nan, "completed": False,
            "fraction": min(max(done, 0.0), 1.0), "error": error}


def _last_time(result: Result | None) -> float | None:
    return float(result.time[-1]) if result is not None and len(result.data) else None


def violation(row: Mapping[str, Any], constraints: Constraints) -> tuple[float, list[str]]:
    """How far a run violates the constraints (0: admissible) and which ones."""
    if not row["completed"]:
        return 10.0 + 10.0 * (1.0 - row["fraction"]), ["failed"]
    amount, which = 0.0, []
    if not all(math.isfinite(row[k]) for k in ("M_e", "sigma_e")):
        return 10.0, ["no metrics"]
    sat = row["saturated"]
    if math.isfinite(sat) and sat > constraints.max_saturation:
        amount += (sat - constraints.max_saturation) / max(constraints.max_saturation, 1e-6)
        which.append("saturated")
    ch = row["chatter"]
    if math.isfinite(ch) and ch > constraints.max_chatter:
        amount += (ch - constraints.max_chatter) / constraints.max_chatter
        which.append("observer")
    return amount, which


# ---------------------------------------------------------------------------------------------
# where the runs go: the sweep's workers (local processes or Dask), one pool per scenario


_WORKER_JOB: list[Any] = []   # the job of a local pool worker (set by its initializer)


def _run_one(job: Any, params: tuple[tuple[str, Any], ...]) -> dict[str, Any]:
    sc = job.scenario
    try:
        res = _sweep._system(job).run(parameters=dict(params), coupling=job.coupling,
                                      progress=False)
    except SimulationError as err:
        return _failed(_last_time(err.result), sc, str(err))
    if not res.completed:                 # an engine that stops a run cleanly but early
        return _failed(_last_time(res), sc, str(res.error))
    return probe(res)


def _init_worker(job: Any) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # Ctrl-C is the tuner's, in the main process
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # so is SIGTERM to the process group
    _WORKER_JOB[:] = [job]
    try:
        _sweep._system(job)
    except SimulationError:
        pass                                       # each run tries again and reports it


def _local_run(index: int, params: tuple[tuple[str, Any], ...]) -> tuple[int, dict[str, Any]]:
    return index, _run_one(_WORKER_JOB[0], params)


def _dask_run(job: Any, index: int, params: tuple[tuple[str, Any], ...]
              ) -> tuple[int, dict[str, Any]]:
    return index, _run_one(job, params)


def lean(scenario: Scenario) -> Scenario:
    """The scenario recording only what :func:`probe` reads."""
    want = [*(scenario.metrics.error or ("reference.angle_ref", "plant.angle")),
            scenario.metrics.energy, "controller.pump_speed_cmd", "controller.x2_hat"]
    have = {f"{f}.{v}" for f, spec in scenario.fmus.items() for v in spec.variables}
    every = {"record_every": 1} if any(f.name == "record_every" for f in fields(scenario)) \
        else {}                           # every sample: the chatter index needs them all
    return replace(scenario, record=[q for q in dict.fromkeys(want) if q and q in have], **every)


class RunPool:
    """Runs of one scenario with per-run parameters, on local worker processes (``workers``;
    0 = in this process) or a Dask cluster (``scheduler``). The workers are the sweep's: each
    builds the FMUs once and resets them between runs, so a run's result does not depend on
    which worker ran it or what it ran before. Use as a context manager."""

    def __init__(self, scenario: Scenario, *, workers: int | None = None,
                 scheduler: str | None = None, coupling: str | None = None):
        self.job = _sweep._Job(key=uuid.uuid4().hex, scenario=lean(scenario), names=(),
                               coupling=coupling)
        self.scheduler = scheduler
        self.workers = (os.cpu_count() or 1) if workers is None else workers
        self._pool: ProcessPoolExecutor | None = None
        self._client: Any = None
        self._shared: Any = None

    def __enter__(self) -> "RunPool":
        if self.scheduler:
            try:
                from distributed import Client
            except ImportError as exc:
                raise RuntimeError(f"--scheduler needs dask's distributed package ({exc})"
                                   ) from None
            spec_paths = {spec.path for spec in self.job.scenario.fmus.values()}
            remote = replace(self.job, fmu_bytes={str(p): Path(p).read_bytes()
                                                  for p in spec_paths})
            self._client = Client(self.scheduler, timeout="30s")
            self.workers = len(self._client.scheduler_info()["workers"])
            self._shared = self._client.scatter(remote, broadcast=True)
        elif self.workers > 0:
            self._pool = ProcessPoolExecutor(max_workers=self.workers,
                                             mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_init_worker, initargs=(self.job,))
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
        if self._client is not None:
            try:
                self._client.run(_sweep._forget, self.job.key)
            finally:
                self._client.close()
                self._client = None
        _sweep._forget(self.job.key)

    @property
    def backend(self) -> str:
        if self.scheduler:
            return f"dask {self.scheduler}"
        return "local processes" if self.workers else "this process"

    def map(self, runs: Sequence[Mapping[str, Any]], done: Callable[[], None] | None = None
            ) -> list[dict[str, Any]]:
        """One row (:func:`probe`) per parameter set, in the order given."""
        items = [tuple(sorted(r.items())) for r in runs]
        out: list[dict[str, Any] | None] = [None] * len(items)

        def take(pairs: Iterator[tuple[int, dict[str, Any]]]) -> None:
            for i, row in pairs:
                out[i] = row
                if done is not None:
                    done()

        if self._client is not None:
            from distributed import as_completed as dask_completed
            futures = [self._client.submit(_dask_run, self._shared, i, p, pure=False)
                       for i, p in enumerate(items)]
            try:
                take(f.result() for f in dask_completed(futures))
            finally:
                self._client.cancel(futures)
        elif self._pool is not None:
            futures = [self._pool.submit(_local_run, i, p) for i, p in enumerate(items)]
            try:
                take(f.result() for f in as_completed(futures))
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
        else:
            take((i, _run_one(self.job, p)) for i, p in enumerate(items))
        return [r for r in out if r is not None]


# ---------------------------------------------------------------------------------------------
# tuning


@dataclass
class Evaluation:
    """One candidate: its parameter values, its runs (one per plant sample) and its score."""

    index: int                      # 0 = the starting point (defaults), then 1, 2, ...
    values: dict[str, float]
    rows: list[dict[str, Any]]
    objective: float                # the aggregated objective (NaN if a run was rejected)
    score: float                    # what the optimizer minimizes (objective, or penalty)
    rejected: list[str]             # per rejected run: "sample i: why"

    @property
    def admissible(self) -> bool:
        return not self.rejected


@dataclass
class TuneResult:
    scenario: str
    controller: str
    space: tuple[Param, ...]
    objective: str
    robust: int
    robust_stat: str
    robust_seed: int | None
    budget: int
    seed: int
    start: Evaluation               # the defaults (scenario + overlays), not counted in budget
    history: list[Evaluation]       # the budget's evaluations, in order
    interrupted: bool = False
    terminated: bool = False       # interrupted by SIGTERM rather than Ctrl-C
    wall_time: float = 0.0
    workers: int = 0
    backend: str = ""
    base_parameters: dict[str, Any] = field(default_factory=dict)

    @property
    def best(self) -> Evaluation:
        """The admissible evaluation with the lowest objective (the start if none is better)."""
        pool = [e for e in [self.start, *self.history] if e.admissible]
        if not pool:
            return min([self.start, *self.history], key=lambda e: (e.score, e.index))
        return min(pool, key=lambda e: (e.objective, e.index))

    @property
    def runs(self) -> int:
        return sum(len(e.rows) for e in [self.start, *self.history])

    @property
    def rejected_runs(self) -> int:
        return sum(len(e.rejected) for e in [self.start, *self.history])

    @property
    def rejected_candidates(self) -> int:
        return sum(1 for e in self.history if not e.admissible)

    def overlay(self) -> dict[str, float]:
        return {f"controller.{k}": v for k, v in self.best.values.items()}

    def comments(self) -> list[str]:
        b = self.best
        robust = (f"{self.robust_stat} over {self.robust} plant samples of the [sweep] table"
                  f" (seed {self.robust_seed})" if self.robust else "nominal plant")
        status = "interrupted (Ctrl-C) after" if self.interrupted else "budget"
        return [f"vsphs tune: {CONTROLLERS[self.controller][1]} tuned on {self.scenario}",
                f"objective: {self.objective}, {robust}",
                f"{status} {len(self.history)} of {self.budget} evaluations"
                f" ({self.runs} runs, {self.rejected_runs} rejected), CMA-ES seed {self.seed}",
                f"objective: default {_fmt(self.start.objective)} -> tuned {_fmt(b.objective)}",
                "bounds: " + ", ".join(f"{p.name} {p.low:g}..{p.high:g}"
                                        f"{' (log)' if p.log else ''}" for p in self.space),
                f"date: {datetime.now(timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ')}"]

    def to_json(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "controller": self.controller,
                "objective": self.objective, "robust": self.robust,
                "robust_stat": self.robust_stat, "robust_seed": self.robust_seed,
                "budget": self.budget, "seed": self.seed, "evaluations": len(self.history),
                "runs": self.runs, "rejected_runs": self.rejected_runs,
                "rejected_candidates": self.rejected_candidates,
                "interrupted": self.interrupted, "wall_time": self.wall_time,
                "workers": self.workers, "backend": self.backend,
                "default": {"values": self.start.values, "objective": self.start.objective},
                "tuned": {"values": self.best.values, "objective": self.best.objective},
                "history": [{"index": e.index, "objective": e.objective, "score": e.score,
                             "rejected": e.rejected, "values": e.values}
                            for e in self.history]}


def _fmt(x: float) -> str:
    return "rejected" if not math.isfinite(x) else f"{x:.5g}"


def plant_samples(scenario: Scenario, n: int, seed: int | None = None
                  ) -> list[dict[str, float]]:
    """The first ``n`` samples of the scenario's [sweep] table (its seed unless given), as
    parameter dicts; ``n = 0``: the nominal plant only ([{}])."""
    if n == 0:
        return [{}]
    spec = scenario.sweep
    if spec is None:
        raise UsageError(f"--robust {n}: {scenario.path} has no [sweep] table to draw plant"
                             " samples from (use sweep_case1 or sweep_case2, or add one)")
    values = _sweep.draw_samples(spec, n, seed)
    names = [p.name for p in spec.parameters]
    return [dict(zip(names, (float(v) for v in row))) for row in values]


def _defaults(scenario: Scenario, space: Sequence[Param], base: Mapping[str, Any]
              ) -> dict[str, float]:
    ctrl = scenario.fmus["controller"]
    out = {}
    for p in space:
        q = f"controller.{p.name}"
        out[p.name] = float(base[q]) if q in base else float(ctrl.start_value(p.name))
    return out


def score_candidate(rows: Sequence[Mapping[str, Any]], objective: Objective, stat: str,
                    constraints: Constraints) -> tuple[float, float, list[str]]:
    """(objective, score, rejected) of one candidate's runs."""
    total, rejected = 0.0, []
    values = []
    for i, row in enumerate(rows):
        amount, which = violation(row, constraints)
        if which:
            total += amount
            rejected.append(f"sample {i}: {', '.join(which)}")
        else:
            values.append(objective(row))
    if rejected:
        return math.nan, PENALTY * (1.0 + total), rejected
    agg = max(values) if stat == "max" else float(np.mean(values))
    if not math.isfinite(agg):
        return math.nan, PENALTY, ["objective not finite"]
    return agg, agg, []


def tune(scenario: Scenario, controller: str, *, space: Sequence[Param] | None = None,
         objective: str | Objective = "M_e", robust: int = 0, robust_stat: str = "mean",
         robust_seed: int | None = None, budget: int = 64, seed: int = 1,
         workers: int | None = None, scheduler: str | None = None,
         coupling: str | None = None, constraints: Constraints = Constraints(),
         base_parameters: Mapping[str, Any] | None = None, popsize: int | None = None,
         progress: bool | None = None,
         on_generation: Callable[[TuneResult], None] | None = None,
         samples: Sequence[Mapping[str, Any]] | None = None) -> TuneResult:
    """Tune ``controller``'s parameters on ``scenario`` with CMA-ES (module docstring).

    ``base_parameters`` ({"controller.k3": 40.0, ...}, e.g. an overlay) apply to every run; the
    tuned values start from them (else from the scenario's). ``budget`` counts candidate
    evaluations (each ``max(robust, 1)`` runs), beside the one evaluation of the start.
    ``samples`` (parameter dicts, one per run of a candidate) replaces the first ``robust``
    samples of the [sweep] table, e.g. with the rig-limiting effects added to each.
    KeyboardInterrupt stops the search; the result so far is returned with ``interrupted``."""
    import cma

    controller = controller_name(controller_mode(controller))
    space = tuple(space) if space is not None else parse_space(controller)
    obj = objective if isinstance(objective, Objective) else Objective(objective)
    if robust < 0:
        raise UsageError(f"--robust {robust}: expected an integer >= 0")
    if robust_stat not in ("mean", "max"):
        raise UsageError(f"--robust-stat {robust_stat!r}: expected mean or max")
    if not 1 <= budget <= MAX_BUDGET:
        raise UsageError(f"--budget {budget}: expected an integer in [1, {MAX_BUDGET}]"
                         " (each evaluation is at least one simulation run)")
    if "controller" not in scenario.fmus:
        raise UsageError(f"{scenario.path}: no FMU instance named 'controller' to tune")
    base = dict(base_parameters or {})
    if samples is not None:
        if len(samples) != max(robust, 1):
            raise UsageError(f"{len(samples)} samples given for --robust {robust}: expected"
                                 f" {max(robust, 1)}")
        samples = [dict(x) for x in samples]
    else:
        samples = plant_samples(scenario, robust, robust_seed)
    r_seed = None if robust == 0 else (scenario.sweep.seed if robust_seed is None
                                       else robust_seed)
    mode = controller_mode(controller)
    start_values = _defaults(scenario, space, base)
    dim = len(space)
    lam = popsize or (4 + int(3 * math.log(dim)))

    def runs_of(values: Mapping[str, float]) -> list[dict[str, Any]]:
        gains = {f"controller.{k}": v for k, v in values.items()}
        return [{**base, **s, **gains, "controller.mode": mode} for s in samples]

    def evaluation(index: int, values: dict[str, float], rows: list[dict[str, Any]]
                   ) -> Evaluation:
        o, s, rej = score_candidate(rows, obj, robust_stat, constraints)
        return Evaluation(index, values, rows, o, s, rej)

    result = TuneResult(scenario=scenario.name, controller=controller, space=space,
                        objective=obj.text, robust=robust, robust_stat=robust_stat,
                        robust_seed=r_seed, budget=budget, seed=seed, start=None,  # type: ignore
                        history=[], base_parameters=base)
    rng = np.random.default_rng(seed)
    x0 = [min(max(p.to_unit(start_values[p.name]), 0.05), 0.95) for p in space]
    es = cma.CMAEvolutionStrategy(x0, 0.2, {
        "bounds": [0.0, 1.0], "popsize": lam, "seed": np.nan,
        "randn": lambda n, d: rng.standard_normal((n, d)),
        "verbose": -9, "verb_log": 0, "verb_disp": 0, "maxfevals": budget})

    bar = _bar(budget * len(samples), progress, f"tune {controller}")
    wall = _time.perf_counter()
    try:
        with RunPool(scenario, workers=workers, scheduler=scheduler, coupling=coupling) as pool:
            result.workers, result.backend = pool.workers, pool.backend
            tick = (lambda: bar.update(1)) if bar is not None else None
            result.start = evaluation(0, start_values, pool.map(runs_of(start_values)))
            try:
                while len(result.history) < budget and not es.stop():
                    zs = es.ask()
                    todo = zs[:budget - len(result.history)]
                    cands = [{p.name: p.from_unit(z[j]) for j, p in enumerate(space)}
                             for z in todo]
                    flat = [r for c in cands for r in runs_of(c)]
                    rows = pool.map(flat, tick)
                    k = len(samples)
                    evals = [evaluation(len(result.history) + i + 1, c, rows[i * k:(i + 1) * k])
                             for i, c in enumerate(cands)]
                    result.history.extend(evals)
                    if len(todo) == len(zs):
                        es.tell(zs, [e.score for e in evals])
                    if bar is not None:
                        bar.set_postfix_str(f"best {_fmt(result.best.objective)},"
                                            f" rejected {result.rejected_runs}")
                    if on_generation is not None:
                        on_generation(result)
            except KeyboardInterrupt as exc:
                result.interrupted = True
                result.terminated = isinstance(exc, Terminated)
    finally:
        if bar is not None:
            bar.close()
    result.wall_time = _time.perf_counter() - wall
    return result


def _bar(total: int, progress: bool | None, desc: str):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm
    return tqdm(total=total, unit="run", desc=desc, file=sys.stderr, mininterval=0.25)


# ---------------------------------------------------------------------------------------------
# evaluation of parameter sets beyond the tuning runs (held-out scenarios)


@dataclass
class Score:
    """The metrics of one parameter set on one scenario: means over the plant samples (one on
    the nominal plant), the objective aggregated like the tuner's, and the p95 of M_e."""

    M_e: float
    sigma_e: float
    energy: float
    objective: float
    M_e_p95: float
    runs: int
    rejected: int
    M_e_runs: list[float] = field(default_factory=list)       # per plant sample, in order
    sigma_e_runs: list[float] = field(default_factory=list)
    rejected_runs: list[int] = field(default_factory=list)    # indices of rejected samples


def evaluate(scenario: Scenario, sets: Mapping[str, Mapping[str, Any]], *,
             objective: str | Objective, samples: Sequence[Mapping[str, float]] = ({},),
             stat: str = "mean", constraints: Constraints = Constraints(),
             workers: int | None = None, scheduler: str | None = None,
             coupling: str | None = None) -> dict[str, Score]:
    """Run each parameter set ({"controller.mode": ControllerMode.DESO_OFRBC, "controller.k1": ...}) on every plant
    sample of ``scenario``; the scores by set label."""
    obj = objective if isinstance(objective, Objective) else Objective(objective)
    labels = list(sets)
    flat = [{**sets[label], **s} for label in labels for s in samples]
    with RunPool(scenario, workers=workers, scheduler=scheduler, coupling=coupling) as pool:
        rows = pool.map(flat)
    out = {}
    k = len(samples)
    for i, label in enumerate(labels):
        part = rows[i * k:(i + 1) * k]
        o, _, rej = score_candidate(part, obj, stat, constraints)
        ok = [r for r in part if r["completed"]]

        def mean(key: str) -> float:
            v = [r[key] for r in ok if math.isfinite(r[key])]
            return float(np.mean(v)) if v and len(ok) == len(part) else math.nan
        m_e = [r["M_e"] for r in ok]
        out[label] = Score(M_e=mean("M_e"), sigma_e=mean("sigma_e"), energy=mean("energy"),
                           objective=o if not rej else math.nan,
                           M_e_p95=float(np.percentile(m_e, 95)) if len(ok) == len(part)
                           else math.nan, runs=len(part), rejected=len(rej),
                           M_e_runs=[float(r["M_e"]) for r in part],
                           sigma_e_runs=[float(r["sigma_e"]) for r in part],
                           rejected_runs=[j for j, r in enumerate(part)
                                          if violation(r, constraints)[1]])
    return out


def plot_convergence(results: Sequence[TuneResult], path: str | Path,
                     title: str | None = None) -> Path:
    """Objective of each evaluation (dots; rejected ones as crosses at the top) and the best
    admissible so far (line), one panel per tuning result."""
    from matplotlib.figure import Figure
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    n = len(results)
    fig = Figure(figsize=(4.2 * n, 3.4))
    for i, res in enumerate(results):
        ax = fig.add_subplot(1, n, i + 1)
        idx = np.array([e.index for e in res.history])
        obj = np.array([e.objective for e in res.history])
        ok = np.isfinite(obj)
        best, run = [], res.start.objective if res.start.admissible else math.inf
        for e in res.history:
            if e.admissible and e.objective < run:
                run = e.objective
            best.append(run)
        ax.plot(idx[ok], obj[ok], ".", color="0.6", label="evaluation")
        if (~ok).any():
            top = np.nanmax(obj) if ok.any() else 1.0
            ax.plot(idx[~ok], np.full((~ok).sum(), top), "x", color="tab:red", ms=4,
                    label="rejected")
        ax.plot(idx, best, "-", color="tab:blue", label="best so far")
        if res.start.admissible:
            ax.axhline(res.start.objective, color="k", ls=":", lw=1, label="default")
        if ok.any() and np.nanmin(obj) > 0:
            ax.set_yscale("log")
        ax.set(xlabel="evaluation", ylabel=res.objective if len(res.objective) < 30
               else "objective", title=f"{CONTROLLERS[res.controller][1]} on {res.scenario}")
        ax.title.set_fontsize(9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path
