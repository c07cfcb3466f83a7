"""Monte Carlo robustness sweeps: ``python -m vsphs sweep SCENARIO``.

A scenario's ``[sweep]`` table (see :mod:`vsphs.study.scenario`) states how many parameter samples to
draw, the seed, the controllers and one distribution per sampled parameter. Every sample is
run once per controller; each run is scored with the scenario's metrics (docs/metrics.md).

Reproducibility: all samples are drawn up front, sample after sample (row i of
``rng.random((N, P))`` with ``rng = numpy.random.default_rng(seed)``, mapped through each
parameter's distribution), so sample i has the same values whatever the number of samples
after it, the number of workers or the cluster; every run starts from fmi2Reset, so its result
does not depend on which runs a worker did before.

Where the runs execute:

* local processes (default: one per core; ``workers = 0`` runs them in this process): each
  worker extracts and instantiates the FMUs once, in its initializer, and resets them between
  runs;
* a Dask distributed cluster (``scheduler = "tcp://host:8786"``, started with ``dask
  scheduler`` and ``dask worker tcp://host:8786``): the scenario and the bytes of its FMU files
  are pickled into one blob scattered to every worker once, so the workers need no shared file
  system, only Python with this package (``pip install vsphs[dask]``); the scheduler needs only
  dask and distributed: the task functions (:mod:`vsphs.study.dask_task`) travel by value and the
  job as bytes, so it never imports vsphs. At connect time every worker is asked whether it can
  import vsphs; if one cannot, the sweep stops before any run and says what each side needs.
  Each worker writes the FMUs to a local temporary folder and keeps one
  :class:`~vsphs.study.master.System` per worker thread until the sweep ends.

Failed runs (:class:`~vsphs.engine.execution.SimulationError`) do not stop the sweep: they are rows with
``completed = False``, NaN metrics and the error message.

Results on disk: with ``out_csv`` (samples.csv), every finished run is appended to
``samples.partial.csv`` beside it and flushed at once; an interrupted sweep (Ctrl-C) keeps them
there and raises :class:`SweepInterrupted` saying how many; ``resume = True`` reads them back
(or a complete samples.csv, to extend it with more samples), checks that they belong to the
same samples, and runs only the missing ones. When the sweep is complete, samples.csv is
written atomically in (sample, controller) order and the partial file removed: a previous
samples.csv stays untouched until then.
"""

from __future__ import annotations

import atexit
import contextlib
import csv
import io
import math
import multiprocessing
import os
import shutil
import signal
import sys
import tempfile
import threading
import time as _time
import uuid
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path
from statistics import NormalDist
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from ..engine.errors import Terminated
from ..engine.execution import SimulationError
from ..engine.files import read_text
from ..engine.fmucache import cached_fmu_file
from .master import System
from .metrics import metrics_of
from .scenario import Scenario
from .paper import CONTROLLERS, SweepParameter, SweepSpec, controller_mode

__all__ = ["METRICS", "PERCENTILES", "SweepInterrupted", "SweepResult", "draw_samples",
           "run_sweep", "same_rows", "scheduler_address"]

METRICS = ("M_e", "sigma_e", "mu_e", "energy")
PERCENTILES = (5, 50, 95)


# ---------------------------------------------------------------------------------------------
# samples


def _from_uniform(p: SweepParameter, u: np.ndarray) -> np.ndarray:
    if p.kind == "uniform":
        return p.a + (p.b - p.a) * u
    if p.kind == "scale":
        return p.nominal * (p.a + (p.b - p.a) * u)
    if p.kind == "normal":
        dist = NormalDist(p.a, p.b)
        return np.array([dist.inv_cdf(x) for x in u.tolist()], dtype=np.float64)
    raise ValueError(f"{p.name}: unknown distribution {p.kind!r}")


def draw_samples(spec: SweepSpec, samples: int | None = None, seed: int | None = None
                 ) -> np.ndarray:
    """The (samples, parameters) matrix of parameter values; row i is sample i."""
    n = spec.samples if samples is None else samples
    rng = np.random.default_rng(spec.seed if seed is None else seed)
    u = rng.random((n, len(spec.parameters)))
    u = np.clip(u, 2.0 ** -53, 1.0 - 2.0 ** -53)  # inside (0, 1) for the normal's quantile
    out = np.empty_like(u)
    for j, p in enumerate(spec.parameters):
        out[:, j] = _from_uniform(p, u[:, j])
    return out


# ---------------------------------------------------------------------------------------------
# what a worker does


@dataclass(frozen=True)
class _Task:
    sample: int
    controller: str
    values: tuple[float, ...]


@dataclass
class _Job:
    """Everything a worker needs, picklable: the scenario, the sampled names, the coupling and,
    for remote workers, the bytes of the FMU files keyed by the path the scenario names."""

    key: str
    scenario: Scenario
    names: tuple[str, ...]
    coupling: str | None
    fmu_bytes: dict[str, bytes] | None = None


# one System per (job, thread) in each worker process; closed at exit or by _forget
_SYSTEMS: dict[tuple[str, int], tuple[System, str | None]] = {}
_SYSTEMS_LOCK = threading.Lock()
_LOCAL_JOB: list[_Job] = []   # the job of a local pool worker (set by its initializer)


def _local_scenario(job: _Job) -> tuple[Scenario, str | None]:
    """The job's scenario with its FMUs written to a temporary folder (remote workers)."""
    if job.fmu_bytes is None:
        return job.scenario, None
    folder = None
    local: dict[str, Path] = {}
    for i, (original, data) in enumerate(job.fmu_bytes.items()):
        path = cached_fmu_file(data, Path(original).name)   # shared, never left over
        if path is None:
            folder = folder or tempfile.mkdtemp(prefix="vsphs_sweep_")
            path = Path(folder) / f"{i}_{Path(original).name}"
            path.write_bytes(data)
        local[original] = path
    fmus = {name: replace(spec, path=local[str(spec.path)])
            for name, spec in job.scenario.fmus.items()}
    return replace(job.scenario, fmus=fmus), folder


def _system(job: _Job) -> System:
    key = (job.key, threading.get_ident())
    with _SYSTEMS_LOCK:
        entry = _SYSTEMS.get(key)
    if entry is None:
        scenario, folder = _local_scenario(job)
        entry = (System(scenario), folder)
        with _SYSTEMS_LOCK:
            _SYSTEMS[key] = entry
    return entry[0]


def _forget(job_key: str | None = None) -> int:
    """Close the cached systems of one job (all jobs: None); returns how many."""
    with _SYSTEMS_LOCK:
        keys = [k for k in _SYSTEMS if job_key is None or k[0] == job_key]
        entries = [_SYSTEMS.pop(k) for k in keys]
    for system, folder in entries:
        system.close()
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)
    return len(entries)


atexit.register(_forget)


def _run_task(job: _Job, task: _Task) -> dict[str, Any]:
    parameters: dict[str, Any] = dict(zip(job.names, task.values))
    parameters["controller.mode"] = controller_mode(task.controller)
    row: dict[str, Any] = {"sample": task.sample, "controller": task.controller,
                           **dict(zip(job.names, task.values))}
    try:
        res = _system(job).run(parameters=parameters, coupling=job.coupling, progress=False)
    except SimulationError as err:   # also an FMU that cannot be instantiated: every row says so
        row.update({m: math.nan for m in METRICS})
        row.update(completed=False, error=str(err))
        return row
    if not res.completed:
        row.update({m: math.nan for m in METRICS})
        row.update(completed=False, error=res.error or res.status)
        return row
    m = metrics_of(res)
    row.update(M_e=m.M_e, sigma_e=m.sigma_e, mu_e=m.mu_e,
               energy=m.energy if m.energy is not None else math.nan, completed=True, error="")
    return row


def _init_local_worker(job: _Job) -> None:
    # Ctrl-C reaches the whole process group: the parent handles it (keeps the finished runs,
    # stops the workers); a worker that raised KeyboardInterrupt would break the pool
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)   # SIGTERM to the group: the parent's too
    _LOCAL_JOB[:] = [job]
    try:
        _system(job)      # extract and instantiate once, before the first task
    except SimulationError:
        pass              # each task tries again and reports the error in its row


def _local_task(task: _Task) -> dict[str, Any]:
    return _run_task(_LOCAL_JOB[0], task)


def run_blob(job_blob: bytes, task: tuple[int, str, tuple[float, ...]]) -> dict[str, Any]:
    """A Dask worker's task (see vsphs.study.dask_task): the job arrives pickled."""
    import pickle
    job = _BLOBS.get(job_blob)
    if job is None:
        job = pickle.loads(job_blob)
        with _SYSTEMS_LOCK:
            _BLOBS.clear()
            _BLOBS[job_blob] = job
    return _run_task(job, _Task(int(task[0]), str(task[1]), tuple(task[2])))


_BLOBS: dict[bytes, _Job] = {}


# ---------------------------------------------------------------------------------------------
# results


@dataclass
class SweepResult:
    """One row per (sample, controller), in that order, plus how the sweep ran."""

    scenario: str
    names: tuple[str, ...]
    controllers: tuple[str, ...]
    samples: int
    seed: int
    rows: list[dict[str, Any]]
    wall_time: float = 0.0
    workers: int = 0
    backend: str = "local"
    files: dict[str, str] = field(default_factory=dict)

    @property
    def runs(self) -> int:
        return len(self.rows)

    @property
    def failures(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if not r["completed"]]

    @property
    def samples_per_second(self) -> float:
        return self.samples / self.wall_time if self.wall_time > 0 else math.nan

    def values(self, controller: str, metric: str) -> np.ndarray:
        """The metric over the completed runs of one controller."""
        return np.array([r[metric] for r in self.rows
                         if r["controller"] == controller and r["completed"]], dtype=float)

    def percentiles(self) -> dict[str, dict[str, dict[str, float]]]:
        """{controller: {"M_e": {"p5": .., "p50": .., "p95": ..}, "sigma_e": {...}}} [deg];
        None for a controller without a completed run (no statistic to give)."""
        out: dict[str, dict[str, dict[str, float]]] = {}
        for c in self.controllers:
            out[c] = {}
            for metric in ("M_e", "sigma_e"):
                v = self.values(c, metric)
                out[c][metric] = {f"p{q}": (float(np.percentile(v, q)) if v.size else None)
                                  for q in PERCENTILES}
        return out

    def write_csv(self, path: str | Path) -> Path:
        """All rows in (sample, controller) order, written atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        header = ["sample", "controller", *self.names, *METRICS, "completed", "error"]
        _write_rows(path, header, self.rows)
        return path

    def plot(self, path: str | Path) -> Path:
        """Box plots of M_e and sigma_e per controller (PNG)."""
        from matplotlib.figure import Figure
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig = Figure(figsize=(9, 4))
        labels = [CONTROLLERS[c][1] for c in self.controllers]
        for i, (metric, label) in enumerate((("M_e", "M_e [deg]"),
                                             ("sigma_e", "sigma_e [deg]"))):
            ax = fig.add_subplot(1, 2, i + 1)
            data = [self.values(c, metric) for c in self.controllers]
            ax.boxplot([d if d.size else [math.nan] for d in data], whis=(5, 95))
            ax.set_xticks(range(1, len(labels) + 1), labels)
            ax.set(ylabel=label, title=f"{label.split()[0]} over {self.samples} samples")
            ax.grid(alpha=0.3, axis="y")
        fig.suptitle(f"{self.scenario}: Monte Carlo sweep (whiskers 5-95 %)", fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        return path

    def format_text(self) -> str:
        speed = (f": {self.samples_per_second:.3g} samples/s, {self.runs / self.wall_time:.3g}"
                 " runs/s" if self.wall_time > 0 else "")
        lines = [f"{self.scenario}: {self.samples} samples x {len(self.controllers)} controllers"
                 f" = {self.runs} runs in {self.wall_time:.2f} s on {self.workers} worker(s)"
                 f" ({self.backend}){speed}",
                 f"sampled: {', '.join(self.names)} (seed {self.seed})", "",
                 f"{'controller':<12} {'runs ok':>7} | {'M_e p5':>8} {'p50':>8} {'p95':>8} |"
                 f" {'sigma_e p5':>10} {'p50':>8} {'p95':>8}   [deg]"]
        pct = self.percentiles()
        for c in self.controllers:
            ok = int(self.values(c, "M_e").size)
            n = sum(1 for r in self.rows if r["controller"] == c)
            m, s = pct[c]["M_e"], pct[c]["sigma_e"]
            if not ok:
                lines.append(f"{CONTROLLERS[c][1]:<12} {ok:>3}/{n:<3} | no completed run: no"
                             " statistics")
                continue
            lines.append(f"{CONTROLLERS[c][1]:<12} {ok:>3}/{n:<3} | {m['p5']:>8.4f}"
                         f" {m['p50']:>8.4f} {m['p95']:>8.4f} | {s['p5']:>10.4f}"
                         f" {s['p50']:>8.4f} {s['p95']:>8.4f}")
        for r in self.failures[:5]:
            lines.append(f"failed: sample {r['sample']} {r['controller']}: {r['error']}")
        if len(self.failures) > 5:
            lines.append(f"... and {len(self.failures) - 5} more failed runs (see the CSV)")
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        return {"scenario": self.scenario, "samples": self.samples, "seed": self.seed,
                "parameters": list(self.names), "controllers": list(self.controllers),
                "runs": self.runs, "failed_runs": len(self.failures),
                "wall_time": self.wall_time, "workers": self.workers, "backend": self.backend,
                "samples_per_second": self.samples_per_second if self.wall_time > 0 else None,
                "percentiles_deg": self.percentiles(), "files": self.files}


# ---------------------------------------------------------------------------------------------
# running


def _tasks(values: np.ndarray, controllers: Sequence[str]) -> list[_Task]:
    return [_Task(i, c, tuple(float(x) for x in values[i]))
            for i in range(values.shape[0]) for c in controllers]


class SweepInterrupted(Exception):
    """Ctrl-C during a sweep; the finished runs are in ``csv``."""

    def __init__(self, done: int, total: int, csv: Path | None, terminated: bool = False):
        self.done, self.total, self.csv = done, total, csv
        self.terminated = terminated      # by SIGTERM rather than Ctrl-C
        where = (f"kept in {csv}; add --resume to continue from them" if csv is not None
                 else "not written (no output file)")
        super().__init__(f"{done} of {total} runs finished, {where}")


_SCHEMES = ("tcp", "tls", "ws", "wss", "ucx", "inproc")


def scheduler_address(text: str) -> str:
    """Check a Dask scheduler address ("tcp://host:8786", "host:8786"); ValueError if it is
    not one."""
    import re
    m = re.fullmatch(r"(?:(?P<scheme>[a-z]+)://)?(?P<host>[A-Za-z0-9_.\-\[\]:]+?)"
                     r"(?::(?P<port>\d{1,5}))?", text.strip())
    if (m is None or (m.group("scheme") and m.group("scheme") not in _SCHEMES)
            or (not m.group("scheme") and not m.group("port"))
            or (m.group("port") and not 0 < int(m.group("port")) < 65536)):
        raise ValueError(f"{text!r}: expected a Dask scheduler address such as"
                         " tcp://10.0.0.5:8786 or 10.0.0.5:8786")
    return text.strip()


def _bar(total: int, progress: bool | None, desc: str):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return None
    from tqdm import tqdm
    return tqdm(total=total, unit="run", desc=desc, file=sys.stderr, mininterval=0.25)


class _RowFile:
    """samples.csv, appended to and flushed after every finished run."""

    def __init__(self, path: Path | None, header: Sequence[str], append: bool):
        self.path = path
        self.header = list(header)
        self.f = None
        if path is None:
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        exists = append and path.is_file() and path.stat().st_size > 0
        self.f = path.open("a" if exists else "w", newline="", encoding="utf-8")
        self.w = csv.writer(self.f)
        if not exists:
            self.w.writerow(self.header)
            self.f.flush()

    def add(self, row: dict[str, Any]) -> None:
        if self.f is None:
            return
        self.w.writerow([_cell(row[h]) for h in self.header])
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self) -> None:
        if self.f is not None:
            self.f.close()
            self.f = None


def _cell(x: Any) -> Any:
    return repr(x) if isinstance(x, float) else x


#: the largest samples.csv (or partial file) read back on --resume [bytes]
ROWS_FILE_LIMIT = 256 * 2**20


def row_problem(row: dict[str, Any], has_energy: bool) -> str | None:
    """What no row computed by :func:`_run_task` holds, or None: a completed run has finite
    metrics (M_e and sigma_e >= 0; the energy finite when the scenario scores it, else NaN) and
    no error; a failed run has NaN metrics and an error message."""
    if row["completed"] not in (True, False):
        return f"completed = {row['completed']!r}: expected True or False"
    for m in METRICS:
        x = row[m]
        if row["completed"]:
            if m == "energy" and not has_energy:
                if not math.isnan(x):
                    return f"energy = {x!r}: expected nan (the scenario scores no energy)"
                continue
            if not math.isfinite(x) or (m in ("M_e", "sigma_e") and x < 0):
                what = "a finite number >= 0" if m in ("M_e", "sigma_e") else "a finite number"
                return f"{m} = {x!r} on a completed run: expected {what}"
        elif not math.isnan(x):
            return f"{m} = {x!r} on a failed run: expected nan"
    if row["completed"] and row["error"]:
        return f"error = {row['error']!r} on a completed run: expected none"
    if not row["completed"] and not row["error"]:
        return "a failed run without an error message"
    return None


def _read_rows(path: Path, names: Sequence[str], has_energy: bool = True
               ) -> list[dict[str, Any]]:
    """The rows of a samples.csv written by a sweep (ValueError if it is not one, or if a row
    holds what no computed row holds: see :func:`row_problem`)."""
    header = ["sample", "controller", *names, *METRICS, "completed", "error"]
    text = read_text(path, "sweep result file", ValueError, limit=ROWS_FILE_LIMIT)
    reader = csv.reader(io.StringIO(text, newline=""))
    first = next(reader, None)
    if first is None:
        raise ValueError(f"{path}: empty (no header line); expected a sweep's samples.csv"
                         f" with the columns {', '.join(header)}")
    if first != header:
        raise ValueError(f"{path}: its columns {', '.join(first)} are not this sweep's"
                         f" {', '.join(header)}")
    rows = []
    for i, cells in enumerate(reader, start=2):
        if len(cells) != len(header):
            continue       # a line cut by the interruption: that run is done again
        try:
            row: dict[str, Any] = {"sample": int(cells[0]), "controller": cells[1]}
            for h, c in zip(header[2:-2], cells[2:-2]):
                row[h] = float(c)
            if cells[-2] not in ("True", "False"):
                raise ValueError
            row["completed"] = cells[-2] == "True"
            row["error"] = cells[-1]
        except ValueError:
            raise ValueError(f"{path}, line {i}: not a sweep row: {cells}") from None
        if row["controller"] not in CONTROLLERS:
            raise ValueError(f"{path}, line {i}: controller {row['controller']!r}: expected one"
                             f" of {', '.join(CONTROLLERS)}")
        problem = row_problem(row, has_energy)
        if problem:
            raise ValueError(f"{path}, line {i} (sample {row['sample']} {row['controller']}):"
                             f" {problem}; a computed row never holds it, so the file was"
                             " edited or is not a sweep's. Correct or delete the line (its run"
                             " is then done again), or drop --resume")
        rows.append(row)
    return rows


@contextlib.contextmanager
def _interrupts_deferred() -> Iterator[None]:
    """Ctrl-C and SIGTERM held back over the block and delivered after it (POSIX; elsewhere the
    block runs as it is): a finished run is then in both the rows and the file, or in neither,
    so the count an interrupted sweep reports is the file's."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _collect(results: Iterable[dict[str, Any]], total: int, progress: bool | None,
             desc: str, sink: _RowFile, rows: list[dict[str, Any]]) -> None:
    bar = _bar(total, progress, desc)
    try:
        for row in results:
            with _interrupts_deferred():
                rows.append(row)
                sink.add(row)
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()


def _local(job: _Job, tasks: list[_Task], workers: int, progress: bool | None,
           sink: _RowFile, rows: list[dict[str, Any]]) -> None:
    if workers == 0:
        try:
            _collect((_run_task(job, t) for t in tasks), len(tasks), progress,
                     job.scenario.name, sink, rows)
        finally:
            _forget(job.key)
        return
    ctx = multiprocessing.get_context("spawn")  # no fork of a process with loaded FMUs
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx,
                               initializer=_init_local_worker, initargs=(job,))
    futures = [pool.submit(_local_task, t) for t in tasks]
    try:
        _collect((f.result() for f in as_completed(futures)), len(tasks), progress,
                 job.scenario.name, sink, rows)
    except BaseException:
        # the runs in flight are abandoned: stop their processes rather than wait for them. The
        # futures are not cancelled first: Python 3.11's pool, finding its processes gone, sets
        # an exception on every pending future and raises InvalidStateError (a traceback on
        # stderr) for one that was cancelled meanwhile.
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.kill()      # they ignore SIGINT and SIGTERM (the parent's to handle)
        pool.shutdown(wait=True)
        raise
    pool.shutdown(wait=True)


def _check_workers(client: Any) -> int:
    """Ask every worker whether it can import vsphs; RuntimeError saying what is missing."""
    from . import dask_task
    answers = client.run(dask_task.probe)
    if not answers:
        raise RuntimeError("the Dask cluster has no workers; start some with"
                           " `dask worker tcp://<scheduler>:8786`")
    bad = {w: a for w, a in answers.items() if not a.get("ok")}
    if bad:
        listed = "; ".join(f"{w}: {a.get('error')}" for w, a in bad.items())
        raise RuntimeError(f"{len(bad)} of {len(answers)} Dask workers cannot import vsphs"
                           f" ({listed}). Each worker needs Python with vsphs and its"
                           " dependencies (pip install 'vsphs[dask]' in the workers'"
                           " environment); the scheduler needs only dask and distributed")
    return len(answers)


class _ByValue:
    """A function that pickles as ``cloudpickle.loads(<its code by value>)``: whoever unpickles
    it (the Dask scheduler included) needs cloudpickle, not the function's module."""

    def __init__(self, fn: Any):
        import cloudpickle
        self.fn = fn
        self.blob = cloudpickle.dumps(fn)
        self.__name__ = getattr(fn, "__name__", "task")

    def __call__(self, *args: Any) -> Any:
        return self.fn(*args)

    def __reduce__(self) -> tuple:
        import cloudpickle
        return (cloudpickle.loads, (self.blob,))


def _dask(job: _Job, tasks: list[_Task], scheduler: str, progress: bool | None,
          sink: _RowFile, rows: list[dict[str, Any]]) -> int:
    try:
        import cloudpickle
        from distributed import Client, as_completed as dask_completed
    except ImportError as exc:
        raise RuntimeError(f"--scheduler needs dask's distributed package ({exc}); pip install"
                           " 'vsphs[dask]'") from None
    import pickle
    from . import dask_task
    remote = replace(job, fmu_bytes={str(p): Path(p).read_bytes()
                                     for p in {spec.path for spec in job.scenario.fmus.values()}})
    blob = pickle.dumps(remote, protocol=pickle.HIGHEST_PROTOCOL)
    # the task functions travel by value: the scheduler need not import vsphs
    cloudpickle.register_pickle_by_value(dask_task)
    run_task = _ByValue(dask_task.run_task)
    try:
        with Client(scheduler, timeout="30s") as client:
            workers = _check_workers(client)
            shared = client.scatter(blob, broadcast=True)
            futures = [client.submit(run_task, shared,
                                     (t.sample, t.controller, t.values), pure=False)
                       for t in tasks]
            try:
                _collect((f.result() for f in dask_completed(futures)), len(tasks), progress,
                         job.scenario.name, sink, rows)
            finally:
                client.cancel(futures)
                try:
                    client.run(dask_task.forget, job.key)
                except Exception:
                    pass
    finally:
        cloudpickle.unregister_pickle_by_value(dask_task)
    return workers


def run_sweep(scenario: Scenario, *, samples: int | None = None, seed: int | None = None,
              controllers: Sequence[str] | None = None, workers: int | None = None,
              scheduler: str | None = None, coupling: str | None = None,
              progress: bool | None = None, out_csv: str | Path | None = None,
              resume: bool = False) -> SweepResult:
    """Run the scenario's sweep. ``samples``, ``seed`` and ``controllers`` override its [sweep]
    table; ``workers`` local processes (default: one per core; 0: in this process), or the
    Dask cluster whose scheduler is at ``scheduler``. ``out_csv``: append each finished run
    there; ``resume``: keep the runs already there. Raises ValueError for a scenario without
    a [sweep] table or an ``out_csv`` of another sweep, SweepInterrupted on Ctrl-C."""
    spec = scenario.sweep
    if spec is None:
        raise ValueError(f"{scenario.path}: no [sweep] table; add one (see scenarios/README.md)")
    ctrl = tuple(controllers) if controllers else spec.controllers
    n = spec.samples if samples is None else samples
    s = spec.seed if seed is None else seed
    if n < 1:
        raise ValueError(f"samples must be >= 1, not {n}")
    if s < 0:
        raise ValueError(f"seed must be >= 0, not {s}")
    values = draw_samples(spec, n, s)
    names = tuple(p.name for p in spec.parameters)
    # the runs are scored only: record just what the metrics read
    needed = [q for q in (*(scenario.metrics.error or ("reference.angle_ref", "plant.angle")),
                          scenario.metrics.energy) if q]
    lean = replace(scenario, record=[q for q in scenario.record if q in needed] or needed,
                   record_every=1)
    job = _Job(key=uuid.uuid4().hex, scenario=lean, names=names, coupling=coupling)
    tasks = _tasks(values, ctrl)
    out = Path(out_csv) if out_csv is not None else None
    partial = partial_path(out) if out is not None else None
    rows: list[dict[str, Any]] = []
    if resume and out is not None:
        source = partial if partial.is_file() else out if out.is_file() else None
        if source is not None:
            wanted = {(t.sample, t.controller): t for t in tasks}
            for r in _read_rows(source, names, scenario.metrics.energy is not None):
                t = wanted.get((r["sample"], r["controller"]))
                if t is None:
                    continue
                if tuple(r[nm] for nm in names) != t.values:
                    raise ValueError(f"{source}: sample {r['sample']} has other parameter values"
                                     f" than this sweep draws (seed {s}); it belongs to another"
                                     " sweep. Use another --out-dir or drop --resume")
                rows.append(r)
            done = {(r["sample"], r["controller"]) for r in rows}
            tasks = [t for t in tasks if (t.sample, t.controller) not in done]
    header = ["sample", "controller", *names, *METRICS, "completed", "error"]
    if partial is not None:
        # the runs kept so far, then one line per finished run; the previous samples.csv
        # stays as it is until this sweep is complete
        _write_rows(partial, header, rows)
    sink = _RowFile(partial, header, append=True)
    total = len(rows) + len(tasks)
    wall = _time.perf_counter()
    try:
        if not tasks:
            used, backend = 0, "nothing left to run"
        elif scheduler:
            used = _dask(job, tasks, scheduler, progress, sink, rows)
            backend = f"dask {scheduler}"
        else:
            used = (os.cpu_count() or 1) if workers is None else workers
            _local(job, tasks, used, progress, sink, rows)
            backend = "local processes" if used else "this process"
    except KeyboardInterrupt as exc:
        sink.close()
        raise SweepInterrupted(len(rows), total, partial,
                               terminated=isinstance(exc, Terminated)) from None
    finally:
        sink.close()
    wall = _time.perf_counter() - wall
    order = {c: i for i, c in enumerate(ctrl)}
    rows.sort(key=lambda r: (r["sample"], order[r["controller"]]))
    res = SweepResult(scenario=scenario.name, names=names, controllers=ctrl, samples=n, seed=s,
                      rows=rows, wall_time=wall, workers=used, backend=backend)
    if out is not None:
        res.write_csv(out)
        partial.unlink(missing_ok=True)
    return res


def partial_path(out_csv: Path) -> Path:
    """Where a sweep appends its finished runs until it is complete (samples.partial.csv)."""
    return out_csv.with_name(f"{out_csv.stem}.partial{out_csv.suffix}")


def _write_rows(path: Path, header: Sequence[str], rows: Sequence[dict[str, Any]]) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            w.writerow([_cell(r[h]) for h in header])
    os.replace(tmp, path)


def same_rows(a: Sequence[dict[str, Any]], b: Sequence[dict[str, Any]]) -> Iterator[str]:
    """Differences between two sweeps' rows (empty: equal sample for sample, bit for bit)."""
    if len(a) != len(b):
        yield f"{len(a)} rows against {len(b)}"
        return
    for ra, rb in zip(a, b):
        for k in ra:
            x, y = ra[k], rb.get(k)
            both_nan = isinstance(x, float) and isinstance(y, float) and math.isnan(x) \
                and math.isnan(y)
            if x != y and not both_nan:
                yield f"sample {ra['sample']} {ra['controller']}: {k} {x!r} != {y!r}"
