"""Helpers for the browser tests: start teach_web, find its page, wait in the page."""

from __future__ import annotations

from pathlib import Path

from irldc_ros_base import topics

ARTIFACTS = Path(__file__).resolve().parents[2] / "out" / "test-artifacts"     # screenshots kept from the run


def start_teach_web(nodes, probe, params=None):
    """Start teach_web on a free port; ``(process, url)`` once its diagnostics say where it serves."""
    diag = probe.listen_topic(topics.DIAGNOSTICS)
    proc = nodes.start("teach_web", {"port": 0, **(params or {})})
    values = probe.wait_for(lambda: probe.diag(diag, "/teach_web"), 60, "teach_web's diagnostics")
    return proc, values["url"]


def web_diag(probe):
    return probe.diag(topics.DIAGNOSTICS.name, "/teach_web") or {}


def open_page(page, url, timeout=30_000):
    page.goto(url)
    page.wait_for_function("window.teach && teach.connected && teach.config !== null", timeout=timeout)


def screenshot(page, name):
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / name
    page.screenshot(path=str(path), full_page=True)
    return path
