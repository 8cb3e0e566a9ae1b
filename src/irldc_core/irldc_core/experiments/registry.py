"""The study registry: ``irldc-experiment NAME`` runs ``STUDIES[NAME]``.

A study is data plus four functions, so a study of another domain (the
highway of paper §5.2, say) plugs in by calling :func:`register` from its own
module with its own task builder, worker function, summary and figures:

* ``tasks(reps, seed, max_budget)`` — a list of small picklable tasks, one per repetition;
* ``run(task)`` — a module-level function (so a worker process can import it)
  returning the CSV rows (:class:`~irldc_core.experiments.grid.Row`) of one task;
* ``summarise(rows)`` — a JSON-ready dict of the numbers the write-up quotes;
* ``plot(rows, summary, out_dir)`` — writes figures, returns their paths.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Dict


@dataclass(frozen=True)
class Study:
    name: str               # the sub-command
    title: str
    figure: str             # the paper's figure it reproduces, e.g. "Fig. 4a"
    tasks: Callable
    run: Callable
    summarise: Callable
    plot: Callable
    in_all: bool = True     # part of ``irldc-experiment all``


STUDIES: Dict[str, Study] = {}


def register(study: Study) -> Study:
    if study.name in STUDIES or study.name in ("all", "list"):
        raise ValueError(f"study {study.name!r} is already registered")
    STUDIES[study.name] = study
    return study
