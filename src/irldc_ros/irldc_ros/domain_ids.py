"""Private DDS domains on one machine: claim a ROS_DOMAIN_ID no other process holds.

Each id (0–101) is an exclusive ``flock`` on a file in ``IRLDC_DOMAIN_LOCK_DIR``
(default ``/tmp/irldc-ros-domains``); the lock lasts as long as the returned handle
(or the process), so parallel sessions and test runs never share a DDS domain.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path

LOCK_DIR = Path(os.environ.get("IRLDC_DOMAIN_LOCK_DIR", "/tmp/irldc-ros-domains"))
N_DOMAINS = 102


def claim_domain_id():
    """``(domain_id, handle)``: a free ROS_DOMAIN_ID, held until ``handle`` is closed."""
    LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = (os.getpid() * 7) % N_DOMAINS
    for i in range(N_DOMAINS):
        domain = (start + i) % N_DOMAINS
        handle = open(LOCK_DIR / f"{domain}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError(f"no free ROS_DOMAIN_ID in 0..{N_DOMAINS - 1}")
