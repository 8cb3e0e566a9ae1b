"""Fixtures for the browser tests: Debian's chromium driven by Playwright, (``probe`` and ``nodes`` come from test/conftest.py).

The browser is the system's (``/usr/bin/chromium``, package ``chromium``; ``./project setup``
installs it when run as root, as in CI); without it these tests skip with one line naming the
package. One browser serves the whole run; each test gets a fresh context (no shared cookies
or storage). Playwright's own waits evaluate JavaScript, which the page's Content-Security-Policy
forbids (``script-src 'self'``), so the test contexts bypass CSP; the page itself never needs it.
"""

import os

import pytest

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="session")
def chromium():
    if not os.access(CHROMIUM, os.X_OK):
        pytest.skip("no /usr/bin/chromium: the browser tests need Debian's package 'chromium' "
                    "(apt-get install chromium; ./project setup installs it when run as root)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="the browser tests need playwright (requirements.txt)")
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        yield browser
        browser.close()


@pytest.fixture
def browser_page(chromium):
    context = chromium.new_context(bypass_csp=True, viewport={"width": 1200, "height": 1000})
    page = context.new_page()
    page.errors = []
    page.on("pageerror", lambda exc: page.errors.append(str(exc)))
    yield page
    context.close()
