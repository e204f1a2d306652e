"""report/index.html: its data inside, its figures and CSV files linked beside it, nothing from
the network, and working in a real browser (Debian's headless chromium,
driven by selenium through Debian's chromedriver; skipped where they are not installed —
CI installs them)."""
import json
import os
import re
import shutil
import tempfile
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
import pandas as pd
import pytest

from cmpbench.report import write_report
from cmpbench.report.html import _projection, _thin
from cmpbench.results import read_paths, row_key
from cmpbench.execution import run_suite
from cmpbench.suite import parse_suite

CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    suite = parse_suite({"name": "html", "max_queries": 6, "budget_s": 5, "scenarios": ["sphere-v1"],
                         "planners": ["great-circle", "straight-projection"]})
    run_suite(suite, out, progress=False)
    files = write_report(out, html=True)
    assert out / "report" / "index.html" in files
    return out


def test_the_page_links_its_figures_and_csv_files_and_fetches_nothing(page):
    report = page / "report"
    text = (report / "index.html").read_text()
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:|//)|url\(\s*["']?https?:|@import""", text)
    assert "data:" not in text                                    # nothing embedded a second time
    pngs = sorted((report / "figures").glob("*.png"))
    assert pngs and all(f'src="figures/{p.name}"' in text for p in pngs)
    csvs = [page / "runs.csv", *sorted(report.glob("*.csv"))]
    assert len(csvs) > 1 and all(f'href="{os.path.relpath(c, report)}"' in text for c in csvs)
    linked = re.findall(r'(?:src|href)="([^"#]+)"', text)
    assert linked and all((report / unquote(link)).is_file() for link in linked)
    md_tables = sum(f.read_text().count("\n|---") for f in (page / "report").glob("*.md"))
    assert text.count('<table class="data"') == md_tables + 1  # + the table of all runs
    data = json.loads(re.search(r'<script type="application/json" id="cmpbench-data">(.*?)</script>', text, re.S)[1])
    runs = pd.read_csv(page / "runs.csv", dtype={"query_id": str})
    assert sum(len(v) for v in data["queries"]["sphere-v1"].values()) == len(runs)
    solved = runs[(runs["status"] == "success") & (runs["repetition"] == 0)]
    info = data["paths"]["sphere-v1"]
    drawn = [p for v in info["paths"].values() for p in v.values()]
    assert len(drawn) == len(solved) and all(len(p) % info["dim"] == 0 and 2 <= len(p) // info["dim"] <= 64 for p in drawn)
    axes, _ = _projection("sphere-v1")
    stored = read_paths(page)
    for r in solved.to_dict("records"):                        # each drawn path within half a step of its path
        flat = np.array(info["paths"][r["query_id"]][r["config"]]).reshape(-1, info["dim"])
        decoded = info["origin"] + np.cumsum(flat, axis=0) * info["step"]
        assert np.abs(decoded - _thin(stored[row_key(r)]) @ axes).max() <= info["step"] / 2 + 1e-12


@pytest.fixture()
def browser():
    if not (CHROMIUM and CHROMEDRIVER):
        missing = "Debian's chromium and chromium-driver are not installed (scripts/system-deps.sh installs them)"
        if os.environ.get("CI") == "true":
            pytest.fail(missing)  # CI installs them: a skip there would hide a broken install
        pytest.skip(missing)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    with tempfile.TemporaryDirectory() as profile:
        options = webdriver.ChromeOptions()
        options.binary_location = CHROMIUM
        for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
                    "--window-size=1400,1000"):
            options.add_argument(arg)
        options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
        driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
        try:
            yield driver
        finally:
            driver.quit()


def _shown(table) -> list:
    from selenium.webdriver.common.by import By

    return [r for r in table.find_elements(By.CSS_SELECTOR, "tbody tr") if r.is_displayed()]


def test_the_page_renders_without_errors_and_its_filters_and_drilldown_work(page, browser):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    browser.get((page / "report" / "index.html").as_uri())
    runs = pd.read_csv(page / "runs.csv", dtype={"query_id": str})
    table = browser.find_element(By.ID, "runs-table")
    bar = browser.execute_script("return arguments[0].closest('.tablewrap').previousElementSibling", table)
    before = len(_shown(table))
    status = next(s for s in bar.find_elements(By.TAG_NAME, "select") if s.get_attribute("data-column") == "status")
    Select(status).select_by_value("success")
    after = len(_shown(table))
    print(f"runs table: {before} rows shown before the status filter, {after} after")
    assert before == len(runs) and after == (runs["status"] == "success").sum() < before
    assert bar.find_element(By.CLASS_NAME, "count").text == f"{after} of {before} rows"

    time_header = next(h for h in table.find_elements(By.TAG_NAME, "th") if h.text == "time_s")
    time_header.click()
    times = [float(r.find_elements(By.TAG_NAME, "td")[6].text) for r in _shown(table)]
    assert times == sorted(times)

    failed = runs[runs["status"] != "success"].iloc[0]
    Select(status).select_by_value("")
    row = next(r for r in _shown(table) if r.get_attribute("data-query") == failed["query_id"])
    browser.execute_script("arguments[0].click()", row)
    shown = browser.find_elements(By.CSS_SELECTOR, "#dd-table tbody tr")
    assert len(shown) == (runs["query_id"] == failed["query_id"]).sum()
    assert failed["status"] in {r.find_elements(By.TAG_NAME, "td")[3].text for r in shown}
    panels = browser.find_elements(By.CSS_SELECTOR, "#dd-picture .panel svg polyline")
    solved = runs[(runs["query_id"] == failed["query_id"]) & (runs["status"] == "success") & (runs["repetition"] == 0)]
    assert len(panels) == len(solved)

    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
    assert errors == []


def test_the_linked_figures_and_csv_files_load_from_file_urls(page, browser):
    from selenium.webdriver.common.by import By

    browser.get((page / "report" / "index.html").as_uri())
    images = browser.find_elements(By.CSS_SELECTOR, "img")
    assert len(images) >= len(list((page / "report" / "figures").glob("*.png")))
    browser.execute_script("window.scrollTo(0, document.body.scrollHeight)")
    widths = browser.execute_script(
        "return Array.from(document.images).map((img) => img.complete ? img.naturalWidth : -1)")
    assert widths and all(w > 0 for w in widths), widths                 # every figure decoded
    links = [a.get_property("href") for a in browser.find_elements(By.CSS_SELECTOR, ".downloads a")]
    assert any(link.endswith("/runs.csv") for link in links)
    for link in links:                                                   # absolute file:// URLs as resolved
        url = urlparse(link)
        assert url.scheme == "file" and Path(unquote(url.path)).is_file(), link
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
    assert errors == []
