"""The domains the nodes run on: a domain file as a world, and the hash that ties a file to a session.

:func:`load_world` turns a domain file (or a shipped domain's name) into the
tabular world of its kind — :class:`irldc_core.GridWorld`,
:class:`irldc_core.ArenaWorld` or :class:`irldc_core.domains.highway.HighwayWorld`
— and refuses a kind these nodes cannot run (:class:`DomainNotSupported`).
:func:`file_sha256` is the hash the session record keeps of the domain file and
the §7 transition model. The MDP the estimator and the simulated teacher plan
on is the core's :func:`irldc_core.domains.arena.planning_mdp`.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from irldc_core import ArenaWorld, GridWorld, load_domain
from irldc_core.failures import ConfigError


class DomainNotSupported(ConfigError):
    """A domain (or ``domain_mode``) these nodes do not run; the message names the file and the kind."""


def load_world(domain_file):
    """The tabular domain of a domain file: a :class:`GridWorld`, :class:`ArenaWorld` or ``HighwayWorld``."""
    spec = load_domain(domain_file)
    if spec.kind == "grid":
        return GridWorld(spec)
    if spec.kind == "arena":
        return ArenaWorld(spec)
    if spec.kind == "highway":
        from irldc_core.domains.highway import HighwayWorld
        return HighwayWorld(spec)
    raise DomainNotSupported(f"{spec.source}: kind {spec.kind!r} is not supported by these nodes")


def file_sha256(path):
    """The SHA-256 (hex) of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
