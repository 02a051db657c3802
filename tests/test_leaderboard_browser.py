"""The rendered leaderboard page in a real headless browser (Debian's chromium + chromedriver, installed by
scripts/setup.sh), served over HTTP on 127.0.0.1: sort a column by clicking it, jump with the selector, whole
chart labels, the paper's reference lines, no ablation in the main table, and no script of a hostile entry
runs."""

from __future__ import annotations

import functools
import http.server
import json
import shutil
import threading
from pathlib import Path

import pytest

from scod_bench.evaluation.leaderboard.tables import main_table

REPO = Path(__file__).resolve().parents[1]
CHROMIUM, DRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"


@pytest.fixture(scope="module")
def page_url():
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(REPO / "leaderboard"))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_address[1]}/index.html"
    server.shutdown()


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    assert Path(CHROMIUM).exists() and shutil.which(DRIVER), \
        "chromium and chromium-driver are missing: run scripts/setup.sh (it installs them for the test suite)"
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 f"--user-data-dir={tmp_path_factory.mktemp('chromium')}"):
        opts.add_argument(flag)
    driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
    yield driver
    driver.quit()


def _column(browser, section: str, col: int) -> list[float]:
    from selenium.webdriver.common.by import By

    cells = browser.find_elements(By.CSS_SELECTOR, f"section#{section} tbody tr td:nth-child({col + 1})")
    return [float(c.get_attribute("data-v")) if c.get_attribute("data-v") not in ("None", "") else -1.0
            for c in cells]


def _doc() -> dict:
    return json.loads((REPO / "leaderboard" / "leaderboard.json").read_text())


def test_clicking_a_metric_header_sorts_that_table_both_ways(browser, page_url):
    from selenium.webdriver.common.by import By

    browser.get(page_url)
    section = browser.find_elements(By.CSS_SELECTOR, "section.split")[0].get_attribute("id")
    assert section.startswith("t-test-id-full")
    header = browser.find_element(By.CSS_SELECTOR, f"section#{section} th[data-metric='immovable_accuracy']")
    col = int(header.get_attribute("data-col"))
    header.click()
    first = _column(browser, section, col)
    assert len(first) >= 3 and first == sorted(first, reverse=True)
    header.click()
    second = _column(browser, section, col)
    assert second == sorted(first)


def test_the_selector_jumps_to_a_split_and_every_section_has_a_chart(browser, page_url):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    browser.get(page_url)
    select = Select(browser.find_element(By.ID, "split-select"))
    target = next(o.get_attribute("value") for o in select.options if o.get_attribute("value").startswith("t-test-gen-"))
    select.select_by_value(target)
    assert browser.execute_script("return location.hash") == f"#{target}"
    for section in browser.find_elements(By.CSS_SELECTOR, "section.split"):
        evaluated = section.find_elements(By.CSS_SELECTOR, "tbody tr.evaluated")
        bars = section.find_elements(By.CSS_SELECTOR, "svg.chart g.bar")
        assert len(bars) == len(evaluated) > 0


def test_main_chart_labels_are_whole_short_names_inside_the_chart(browser, page_url):
    from selenium.webdriver.common.by import By

    browser.get(page_url)
    short = {e["method"]["name"]: e["method"]["short_name"] for e in _doc()["entries"]}
    charts = browser.find_elements(By.CSS_SELECTOR, "svg.main-chart")
    assert [c.get_attribute("data-split") for c in charts] == ["test-id", "test-gen"]
    for chart in charts:
        box = chart.rect
        bars = chart.find_elements(By.CSS_SELECTOR, "g.bar")
        assert len(bars) == len(main_table(_doc()))
        for bar in bars:
            label = bar.find_element(By.CSS_SELECTOR, "text.label")
            assert label.text == short[bar.get_attribute("data-method")]
            r = label.rect
            assert box["x"] <= r["x"] and r["x"] + r["width"] <= box["x"] + box["width"], (label.text, r, box)
            assert box["y"] <= r["y"] and r["y"] + r["height"] <= box["y"] + box["height"], (label.text, r, box)


def test_the_paper_numbers_are_drawn_as_labelled_reference_lines(browser, page_url):
    from selenium.webdriver.common.by import By

    browser.get(page_url)
    chart = browser.find_element(By.CSS_SELECTOR, "svg.main-chart[data-split='test-id']")
    raft = chart.find_element(By.CSS_SELECTOR, "g.ref[data-method='RAFT (paper)']")
    line = raft.find_element(By.CSS_SELECTOR, "line")
    assert line.get_attribute("stroke-dasharray") and line.rect["height"] > 50
    assert raft.find_element(By.CSS_SELECTOR, "text").text == "RAFT (paper) 0.970"
    assert chart.rect["x"] <= raft.find_element(By.CSS_SELECTOR, "text").rect["x"]


def test_no_ablation_entry_appears_in_the_main_table(browser, page_url):
    from selenium.webdriver.common.by import By

    browser.get(page_url)
    ablations = {e["method"]["name"] for e in _doc()["entries"] if e["ablation"]}
    rows = browser.find_elements(By.CSS_SELECTOR, "#main-table tbody tr.evaluated")
    names = [r.get_attribute("data-method") for r in rows]
    assert len(names) == len(main_table(_doc())) and not set(names) & ablations
    assert len(browser.find_elements(By.CSS_SELECTOR, "#main-table tbody tr.reported")) == 2


def test_a_page_made_from_hostile_entries_runs_no_script_of_theirs(browser, tmp_path):
    import copy

    from selenium.webdriver.common.by import By

    from scod_bench.evaluation.leaderboard import render_html

    doc = copy.deepcopy(_doc())
    hostile = next(e for e in doc["entries"] if e["kind"] == "evaluated" and not e["ablation"])
    hostile["method"].update(name='<img src=x onerror="window.__pwned=1">', short_name="[click](javascript:x)",
                             url="javascript:window.__pwned=1", description="<script>window.__pwned=1</script>")
    hostile["notes"] = '<svg onload="window.__pwned=1"></svg>'
    (tmp_path / "index.html").write_text(render_html(doc))
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(tmp_path))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        browser.get(f"http://127.0.0.1:{server.server_address[1]}/index.html")
        for d in browser.find_elements(By.TAG_NAME, "details"):  # open every details section
            browser.execute_script("arguments[0].open = true", d)
        assert browser.execute_script("return window.__pwned === undefined")
        hrefs = [a.get_attribute("href") or "" for a in browser.find_elements(By.TAG_NAME, "a")]
        assert hrefs and not any(h.lower().startswith("javascript:") for h in hrefs)
        csp = browser.find_element(By.CSS_SELECTOR, 'meta[http-equiv="Content-Security-Policy"]')
        assert "script-src 'sha256-" in csp.get_attribute("content")  # the page's own script only (sorting tests)
    finally:
        server.shutdown()
