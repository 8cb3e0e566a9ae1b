"""Execution of studies: run their tasks on a ``concurrent.futures`` executor and write their outputs.

The executor is a local :class:`~concurrent.futures.ProcessPoolExecutor` or,
with a scheduler address, a Dask ``distributed`` cluster through
``Client.get_executor()`` — the same ``submit``/``as_completed`` code path.
Results are gathered by task index, so the CSV does not depend on which
worker finished first.
"""

from __future__ import annotations

import contextlib
import csv
import json
import multiprocessing
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from .grid import Row

CSV_FIELDS = Row._fields


class SchedulerError(RuntimeError):
    """The Dask scheduler could not be reached."""


@contextlib.contextmanager
def open_executor(jobs=1, scheduler=None, *, connect_timeout=10):
    """A local process pool of ``jobs`` workers, or the executor of a Dask cluster at ``scheduler``."""
    if scheduler is None:
        # spawn: workers start clean (no inherited threads), as Dask's do.
        with ProcessPoolExecutor(max_workers=jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            yield pool
        return
    from distributed import Client
    from distributed.comm.addressing import parse_address, parse_host_port
    try:
        # A malformed address is refused here: a Client half-built on one hangs 20 s at exit closing itself.
        parse_host_port(parse_address(scheduler)[1])
        client = Client(scheduler, timeout=connect_timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise SchedulerError(f"cannot reach the Dask scheduler at {scheduler!r}: {exc}") from None
    try:
        with client.get_executor(pure=False) as executor:
            yield executor
    finally:
        client.close()


def execute(executor, jobs, progress=None, done=None):
    """Run ``jobs`` — a list of ``(function, task)`` — and return their results in list order.

    ``progress()`` is called once per finished job, ``done(i, result)`` with each result as it arrives.
    """
    futures = {executor.submit(fn, task): i for i, (fn, task) in enumerate(jobs)}
    results = [None] * len(jobs)
    for future in as_completed(futures):
        i = futures[future]
        results[i] = future.result()
        if done is not None:
            done(i, results[i])
        if progress is not None:
            progress()
    return results


def study_methods(study, seed=0, max_budget=None):
    """The arms of ``study`` (the ``method`` labels of its tasks), in the study's order; ``None`` when
    its tasks are not one arm each (the highway and e-puck studies run every arm in one task)."""
    tasks = study.tasks(1, seed, max_budget)
    if not all(isinstance(getattr(t, "method", None), str) for t in tasks):
        return None
    return list(dict.fromkeys(t.method for t in tasks))


def run_studies(studies, *, reps, seed, executor, max_budget=None, methods=None, show_progress=True,
                on_study_done=None):
    """``{study name: rows}`` for every study, all repetitions on one executor.

    ``methods``: run only the tasks of these arms (``task.method``; default every arm); a name
    that is an arm of none of the studies is a ValueError.

    ``on_study_done(study, rows)`` is called as soon as the last repetition of a study is in
    (studies are submitted in order, so the first finish first): a long ``all`` run keeps
    every study it finished even if it is stopped later.
    """
    from tqdm import tqdm

    if methods:
        arms = {m for study in studies for m in (study_methods(study, seed, max_budget) or ())}
        missing = [m for m in methods if m not in arms]
        if missing:
            raise ValueError(f"methods: {missing[0]!r} is an arm of none of {', '.join(s.name for s in studies)}")
    jobs, owner = [], []
    for k, study in enumerate(studies):
        for task in study.tasks(reps, seed, max_budget):
            if methods and task.method not in methods:
                continue
            jobs.append((study.run, task))
            owner.append(k)
    left = [owner.count(k) for k in range(len(studies))]
    results = [None] * len(jobs)

    rows = {}

    def done(i, result):
        results[i] = result
        k = owner[i]
        left[k] -= 1
        if left[k] == 0:            # in task order, whichever worker finished first
            rows[studies[k].name] = [row for j, res in enumerate(results) if owner[j] == k for row in res]
            if on_study_done is not None:
                on_study_done(studies[k], rows[studies[k].name])

    with tqdm(total=len(jobs), unit="rep", desc="repetitions", disable=not show_progress,
              dynamic_ncols=True, smoothing=0.05) as bar:
        execute(executor, jobs, progress=lambda: bar.update(1), done=done)
    return {study.name: rows.get(study.name, []) for study in studies}


def write_csv(path, rows):
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(CSV_FIELDS)
        for r in rows:
            w.writerow([r.study, r.method, r.point, r.repetition, r.critiques, r.extra_pairs,
                        repr(float(r.score)), repr(float(r.normalised))])
    return path


def read_csv(path):
    """The rows of a study CSV written by :func:`write_csv`."""
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        if tuple(reader.fieldnames or ()) != CSV_FIELDS:
            raise ValueError(f"{path}: expected columns {', '.join(CSV_FIELDS)}, got {reader.fieldnames}")
        return [Row(d["study"], d["method"], d["point"], int(d["repetition"]), int(d["critiques"]),
                    int(d["extra_pairs"]), float(d["score"]), float(d["normalised"])) for d in reader]


def write_outputs(study, rows, out_dir, meta):
    """CSV, JSON summary and figures of one study in ``out_dir``; returns the paths written."""
    out_dir = Path(out_dir)
    csv_path = write_csv(out_dir / f"{study.name}.csv", rows)
    summary = dict(study.summarise(rows), **meta)
    json_path = out_dir / f"{study.name}.json"
    json_path.write_text(json.dumps(summary, indent=1, ensure_ascii=False))
    figures = study.plot(rows, summary, out_dir)
    return [csv_path, json_path, *figures]


def now():
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")
