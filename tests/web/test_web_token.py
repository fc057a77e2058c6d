"""Issue 17 item 7: the PFD's own buttons in token mode, in chromium through Playwright.

`sfe serve --token T`: the panel shows a token field (from /api/health `token_required`); before
the token is entered a button gets 401 and says so; entered once, it is kept in sessionStorage,
sent as `Authorization: Bearer`, survives a reload, and never appears in a URL.
"""

from __future__ import annotations

import pytest
from playwright.sync_api import sync_playwright
from test_web_pfd import ARTIFACTS, CHROMIUM, CHROMIUM_ARGS, VIEWPORT, SfeServer, free_port

pytestmark = [pytest.mark.browser, pytest.mark.slow]

TOKEN = "pfd-token-test-0123456789abcdef"


@pytest.fixture(scope="module")
def server_url():
    srv = SfeServer(free_port(), "--token", TOKEN, "--no-exact")
    srv.start()
    yield srv.url
    srv.kill()
    srv.log.close()


def command_status(pg, prefix: str) -> str:
    pg.wait_for_function(
        "(p) => document.getElementById('cmd-status').textContent.startsWith(p)", arg=prefix, timeout=10000
    )
    return pg.text_content("#cmd-status")


def test_token_mode_buttons(server_url):
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            pg = browser.new_page(viewport=VIEWPORT)
            posts: list[dict] = []
            urls: list[str] = []
            pg.on(
                "request",
                lambda r: (urls.append(r.url), r.method == "POST" and posts.append({"url": r.url, **r.headers})),
            )
            pg.goto(server_url + "/")
            pg.wait_for_function("window.__pfd && window.__pfd.frames > 3", timeout=15000)
            pg.wait_for_selector("#token-row:not([hidden])", timeout=10000)

            pg.click("#reset")
            assert "401" in command_status(pg, "/api/reset: 401") and "control token" in pg.text_content("#cmd-status")
            assert "authorization" not in posts[-1]

            pg.fill("#token", TOKEN)
            pg.dispatch_event("#token", "change")
            pg.fill("#alpha-max-deg", "9")
            pg.click("#inject-alpha")
            assert command_status(pg, "/api/inject: ").startswith("/api/inject: 200 ok")
            assert posts[-1]["authorization"] == f"Bearer {TOKEN}"
            pg.wait_for_function(
                "window.__pfd.lastFrame.scenario.events_applied.some(e => e.kind === 'alpha_max')", timeout=5000
            )
            assert pg.evaluate("sessionStorage.getItem('sfe.token')") == TOKEN

            pg.reload()  # entered once: kept for the tab
            pg.wait_for_function("window.__pfd && window.__pfd.frames > 3", timeout=15000)
            assert pg.input_value("#token") == TOKEN
            pg.click("#reset")
            assert command_status(pg, "/api/reset: ").startswith("/api/reset: 200 ok")
            pg.wait_for_function("window.__pfd.lastFrame.scenario.events_applied.length === 0", timeout=5000)
            ARTIFACTS.mkdir(exist_ok=True)
            pg.screenshot(path=str(ARTIFACTS / "pfd_token_mode.png"))
            assert urls and not [u for u in urls if TOKEN in u], "the token appeared in a URL"
        finally:
            browser.close()
