"""The documentation site: built with warnings as errors, then every page opened in headless
Chromium (Debian's chromium and chromium-driver, driven by selenium): no console errors,
every image loaded, every internal link resolves, and the search finds "rate_limits"."""

from __future__ import annotations

import functools
import http.server
import re
import shutil
import subprocess
import sys
import threading
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urljoin, urlparse

import pytest

from .conftest import ROOT

#: One worker runs this module (make test's --dist loadgroup): the site is built once and
#: one browser opens it, not one of each per worker.
pytestmark = pytest.mark.xdist_group("site")

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
needs_browser = pytest.mark.skipif(
    CHROMIUM is None or DRIVER is None,
    reason="the browser test needs Debian's chromium and chromium-driver (make test installs "
           "them where it may run apt as root)")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site, built as `make docs` builds it (fresh, warnings are errors)."""
    out = tmp_path_factory.mktemp("site")
    build = subprocess.run([sys.executable, "-m", "sphinx", "-E", "-W", "--keep-going", "-q",
                            "-b", "html", str(ROOT / "docs"), str(out)],
                           capture_output=True, text=True)
    assert build.returncode == 0, build.stderr[-3000:]
    return out


def test_the_site_builds_without_warnings_and_has_every_section(site):
    for page in ("index", "user-guide", "reference", "beyond", "getting-started", "method",
                 "api", "_generated/model-file", "_generated/cli", "_generated/gallery",
                 "_generated/gallery/car_trailer_park", "_generated/controller-api"):
        assert (site / f"{page}.html").is_file(), page
    reference = (site / "_generated" / "model-file.html").read_text()
    for key in ("rate_limits", "substeps", "trailers", "kappa", "obstacles"):
        assert key in reference, key
    assert "gradflow-gen sweep" in (site / "_generated" / "cli.html").read_text()


def test_the_notebook_page_shows_its_run(site):
    """The site's build runs examples/notebook.ipynb in a real kernel (an error fails the
    build): its page holds the check's verdict, a Trajectory and a figure."""
    import html

    page = html.unescape((site / "_generated" / "notebook.html").read_text())
    assert "rank condition: holds" in page and "Trajectory(mode='pi'" in page
    assert re.search(r'<img[^>]+src="[^"]*_images/[0-9a-f]+\.png"', page)


@pytest.mark.parametrize("module", ["gradflow_codegen.frontend.expressions",
                                    "gradflow_codegen.frontend.python_api",
                                    "gradflow_codegen.derivation.basis",
                                    "gradflow_codegen.codegen.pipeline"])
def test_the_docstring_examples_run(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0, result


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links, self.ids = [], set()

    def handle_starttag(self, tag, attrs):
        attributes = dict(attrs)
        if "id" in attributes:
            self.ids.add(attributes["id"])
        if tag == "a" and attributes.get("href"):
            self.links.append(attributes["href"])


def _parsed(path: Path) -> _Links:
    parser = _Links()
    parser.feed(path.read_text(errors="replace"))
    return parser


def pages(site: Path) -> list[Path]:
    """The site's pages (not the theme's templates under _static/)."""
    return [page for page in sorted(site.rglob("*.html"))
            if page.relative_to(site).parts[0] != "_static"]


def test_every_internal_link_resolves(site):
    parsed = {page: _parsed(page) for page in pages(site)}
    broken = []
    for page, links in parsed.items():
        for href in links.links:
            url = urlparse(href)
            if url.scheme or href.startswith("mailto:"):
                continue
            target = page if not url.path else (page.parent / unquote(url.path)).resolve()
            if target.is_dir():
                target = target / "index.html"
            if not target.exists():
                broken.append(f"{page.relative_to(site)} -> {href}")
            elif url.fragment and target.suffix == ".html":
                ids = parsed[target].ids if target in parsed else _parsed(target).ids
                if unquote(url.fragment) not in ids:
                    broken.append(f"{page.relative_to(site)} -> {href} (no such anchor)")
    assert not broken, "\n".join(broken[:40])


@pytest.fixture(scope="module")
def browser(site):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    handler = functools.partial(Quiet, directory=str(site))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--window-size=1280,900", "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--disable-dev-shm-usage"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(DRIVER), options=options)
    driver.set_page_load_timeout(60)
    try:
        yield driver, f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        driver.quit()
        server.shutdown()
        server.server_close()


#: Per page: how far the page scrolls sideways, the raw dollars left in its prose (math
#: MathJax did not typeset: code, preformatted text and typeset math are left out), the
#: prose or code elements wider than their box, the header's height and the left
#: navigation's links.
LAYOUT = """
const article = document.querySelector('article') || document.querySelector('main');
const prose = article.cloneNode(true);
prose.querySelectorAll('pre, code, script, mjx-container, .MathJax').forEach(e => e.remove());
const wide = Array.from(article.querySelectorAll('p, li, pre, dt, dd, h1, h2, h3, figure, '
                                                + '.cell_output'))
  .filter(e => e.scrollWidth > e.clientWidth + 1).map(e => e.textContent.slice(0, 60));
return {scroll: document.documentElement.scrollWidth - window.innerWidth,
        dollars: prose.textContent.match(/.{0,30}[$].{0,30}/g) || [], wide: wide,
        header: document.querySelector('header').getBoundingClientRect().height,
        navigation: document.querySelectorAll('.bd-sidebar-primary .bd-links a').length,
        math: document.querySelectorAll('mjx-container').length};
"""
#: Pages with no section of their own, so no left navigation: the landing page and Sphinx's.
NO_NAVIGATION = {"index.html", "search.html", "genindex.html"}


def _typeset(driver) -> None:
    """Wait until MathJax (when the page loads it) has typeset the page."""
    from selenium.webdriver.support.ui import WebDriverWait

    WebDriverWait(driver, 30).until(lambda d: d.execute_script(
        "return !window.MathJax || (MathJax.startup && MathJax.startup.promise"
        " && (MathJax.startup.promise.then(() => { window.__typeset = true; }),"
        " window.__typeset === true));"))


@needs_browser
def test_every_page_loads_typeset_and_fits_in_1280_pixels(site, browser):
    """Every page loads without console errors and with every image; formulas are typeset
    by the site's own MathJax (no raw $ in any page's prose, no script from elsewhere);
    nothing scrolls sideways at 1280 x 900, prose and code blocks fit their column; the
    header is one row; every page in a section has its navigation."""
    driver, base = browser
    problems, math = [], {}
    for page in pages(site):
        relative = page.relative_to(site).as_posix()
        driver.get(urljoin(base, relative))
        _typeset(driver)
        images = driver.execute_script(
            "return Array.from(document.images).map(i => [i.currentSrc || i.src, i.complete,"
            " i.naturalWidth]);")
        problems += [f"{relative}: image {src} not loaded" for src, complete, width in images
                     if not (complete and width > 0)]
        problems += [f"{relative}: console {entry['level']}: {entry['message']}"
                     for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]
        found = driver.execute_script(LAYOUT)
        math[relative] = found["math"]
        problems += [f"{relative}: scrolls {found['scroll']} px sideways"] * (found["scroll"] > 0)
        problems += [f"{relative}: raw math {text!r}" for text in found["dollars"]]
        problems += [f"{relative}: wider than its column: {text!r}" for text in found["wide"]]
        problems += [f"{relative}: header {found['header']} px high"] * (found["header"] > 80)
        problems += [f"{relative}: no navigation"] * (found["navigation"] == 0
                                                      and relative not in NO_NAVIGATION)
        scripts = driver.execute_script(
            "return Array.from(document.scripts).map(s => s.src).filter(Boolean);")
        problems += [f"{relative}: script from {src}" for src in scripts
                     if not src.startswith(base)]
    assert not problems, "\n".join(problems[:40])
    assert math["method.html"] > 100 and math["index.html"] >= 5, math


@needs_browser
def test_the_gallery_shows_thumbnails_that_open_each_figure_full_size(site, browser):
    from selenium.webdriver.common.by import By

    driver, base = browser
    figures = sorted(path.stem for path in (site / "_generated" / "gallery").glob("*.html"))
    assert len(figures) >= 19, figures
    driver.get(urljoin(base, "_generated/gallery.html"))
    thumbnails = driver.execute_script(
        "return Array.from(document.querySelectorAll('.gallery-item a img')).map("
        "i => [i.closest('a').getAttribute('href'), i.complete, i.naturalWidth, i.alt]);")
    assert sorted(href.removeprefix("gallery/").removesuffix(".html")
                  for href, *_ in thumbnails) == figures
    assert all(complete and 0 < width <= 400 and alt for _, complete, width, alt in thumbnails)
    href, _, thumbnail_width, _ = thumbnails[0]
    driver.find_element(By.CSS_SELECTOR, f".gallery-item a[href='{href}'] img").click()
    assert driver.current_url.endswith(href)
    full = driver.execute_script("return Array.from(document.querySelectorAll('figure img'))"
                                 ".map(i => [i.complete, i.naturalWidth, i.alt]);")
    assert len(full) == 1 and full[0][0] and full[0][1] >= 3 * thumbnail_width and full[0][2]
    assert driver.find_elements(By.CSS_SELECTOR, ".gallery-model pre")  # its model file


def test_the_c_controller_page_s_example_compiles_with_warnings_as_errors(site, generated,
                                                                          tmp_path):
    """The controller page's C example, against the shipped unicycle's header: its
    ``p[<NAME>_NP] = <NAME>_DEFAULT_PARAMETERS`` has exactly NP initializers."""
    page = (ROOT / "docs" / "_generated" / "controller-api.md").read_text()
    example = re.search(r"^```c\n(.*?)^```", page, flags=re.S | re.M).group(1)
    (tmp_path / "example.c").write_text(example)
    package = generated(ROOT / "models" / "unicycle_stabilize.yaml")
    for real in ("double", "float"):
        build = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                                f"-DGRADFLOW_REAL={real}", f"-I{Path(package.__file__).parent}",
                                "-c", str(tmp_path / "example.c"), "-o", str(tmp_path / "e.o")],
                               capture_output=True, text=True)
        assert build.returncode == 0, build.stderr
    assert (site / "_downloads").is_dir() and any(
        path.name == "unicycle_stabilize_controller.h" for path in (site / "_downloads").rglob("*"))


@needs_browser
def test_the_search_finds_rate_limits(browser):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    driver, base = browser
    driver.get(urljoin(base, "search.html?q=rate_limits"))
    WebDriverWait(driver, 30).until(
        lambda d: d.find_elements(By.CSS_SELECTOR, "#search-results li, ul.search li"))
    results = [element.text for element in
               driver.find_elements(By.CSS_SELECTOR, "#search-results li, ul.search li")]
    assert results and any(re.search(r"(?i)model file|method|rate", text) for text in results)


@needs_browser
def test_a_study_report_opens_with_its_figures_and_no_console_errors(browser, tmp_path):
    """`gradflow-gen sweep` writes report.html: one page, figures embedded (data URIs), the
    per-point table; it opens offline with every image drawn."""
    from selenium.webdriver.common.by import By

    from gradflow_codegen.cli import main

    out = tmp_path / "study"
    assert main(["sweep", str(ROOT / "models" / "unicycle_stabilize.yaml"), "--set",
                 "epsilon=0.05,0.1", "--set", "gamma=0.5,1", "--x0-box=-1,1", "--samples", "3",
                 "-o", str(out), "--quiet"]) == 0
    report = out / "report.html"
    assert "src=\"data:image/png;base64," in report.read_text()
    driver, _ = browser
    driver.get(report.as_uri())
    widths = driver.execute_script(
        "return Array.from(document.images).map(i => i.complete ? i.naturalWidth : 0);")
    assert widths and all(width > 0 for width in widths), widths
    cells = driver.find_elements(By.CSS_SELECTOR, "table tr")
    assert len(cells) >= 1 + 4  # the header and the four grid points
    severe = [entry for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]
    assert not severe, severe
