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

from irldc_core.domains import registry
from irldc_core.failures import ConfigError


class DomainNotSupported(ConfigError):
    """A domain (or ``domain_mode``) these nodes do not run; the message names the file and the kind."""


def load_world(domain_file):
    """The tabular world of a domain file or a shipped domain's name (its kind's row of
    :data:`irldc_core.domains.registry.KINDS`)."""
    return registry.load_world(domain_file)


def file_sha256(path):
    """The SHA-256 (hex) of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()
