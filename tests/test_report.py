"""report.html (master.report): a run's and a sweep's folder on one self-contained page.

Plain tests read the HTML with ``html.parser``: hostile text from the files is escaped, the
figures come in their order and an animation is linked, not inlined, a failed run's page
shows its error, a rerun rewrites the page, a page that cannot be written fails neither the
page's old version nor the run. Browser tests open real runs' and a real sweep's pages in
Chromium (Playwright driving the system's ``chromium``): every image decoded, no console or
page error, the summary's numbers on the page, no request to anything but ``file:`` and
``data:`` URLs; they skip only where Playwright or Chromium is missing
(``scripts/install-optional-system-deps.sh`` installs Chromium)."""

from __future__ import annotations

import csv
import json
import os
import shutil
import struct
import subprocess
import sys
import zlib
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

import pytest

from master import report
from tests.cli_helpers import cli

REPO = Path(__file__).resolve().parent.parent

#: the figures of a run of one pantograph that passes a support: contact force, its histogram,
#: PSD, head displacement, wires, uplift at the supports
RUN_FIGURES = 6


def _cli(args, fmu_dir, cwd):
    return cli(args, cwd, fmu_dir)


class _Page(HTMLParser):
    """The tags (name, attributes) and the text of an HTML page, as a browser would parse
    them; ``ids``: the text inside each element with an id (``key:<data-key>`` for a
    summary value's cell)."""

    VOID = {"img", "meta", "br", "hr", "input", "link", "source"}

    def __init__(self, text: str):
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict]] = []
        self.text: list[str] = []
        self.ids: dict[str, list[str]] = {}
        self._open: list[str | None] = []
        self.feed(text)
        self.close()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append((tag, a))
        if tag not in self.VOID:
            ident = a.get("id") or (f"key:{a['data-key']}" if a.get("data-key") else None)
            self._open.append(ident)
            if ident:
                self.ids[ident] = []

    def handle_endtag(self, tag):
        if tag not in self.VOID and self._open:
            self._open.pop()

    def handle_data(self, data):
        self.text.append(data)
        for i in self._open:
            if i:
                self.ids[i].append(data)

    def all_text(self) -> str:
        return "".join(self.text)

    def text_of(self, ident: str) -> str:
        return "".join(self.ids[ident])

    def find(self, tag: str) -> list[dict]:
        return [a for t, a in self.tags if t == tag]


def _png(path: Path, width: int = 3, height: int = 2) -> Path:
    """A small valid PNG (grey pixels)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    raw = b"".join(b"\x00" + b"\x80" * width for _ in range(height))
    data = (
        report.PNG_SIGNATURE
        + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(raw))
        + chunk(b"IEND", b"")
    )
    path.write_bytes(data)
    return path


def _folder(path: Path, summary: dict, case_text: str = 'name = "x"\n') -> Path:
    path.mkdir(parents=True, exist_ok=True)
    (path / "summary.json").write_text(json.dumps(summary))
    (path / "case.toml").write_text(case_text)
    return path


# --------------------------------------------------------------------------------------------
# The page's text, without a browser
# --------------------------------------------------------------------------------------------
def test_hostile_text_is_escaped(tmp_path):
    """Markup in the case's name, the summary's strings and keys, the error, the warnings,
    case.toml and a file's name reaches the page as text: no tag, no attribute comes of it."""
    evil = '<script>alert(1)</script>" onmouseover="alert(2)'
    summary = {
        "pantocat_version": "0.2.0</td><td>",
        "case": evil,
        "formulation": "<b>SS</b>",
        "status": "failed",
        "error": "</pre><img src=x onerror=alert(3)>",
        "warnings": ["<iframe src='http://example.com'>"],
        "contact_force": {"mean": 1.5, "<i>k</i>": "<u>v</u>"},
    }
    out = _folder(tmp_path / "run", summary, 'name = "x"\n# </pre><script>alert(4)</script>\n')
    _png(out / 'a"b<c>&.png')
    (out / "x&<y>.txt").write_text("")
    page = _Page(report.write_run_report(out).read_text(encoding="utf-8"))
    tags = {t for t, _ in page.tags}
    assert not tags & {"script", "iframe", "b", "i", "u"}
    for tag, attrs in page.tags:
        assert not [k for k in attrs if k.startswith("on")], (tag, attrs)
    imgs = page.find("img")
    assert len(imgs) == 1 and imgs[0]["src"].startswith("data:image/png;base64,")
    text = page.all_text()
    for s in (evil, summary["error"], summary["warnings"][0], "<i>k</i>", "<u>v</u>"):
        assert s in text  # shown as text, exactly
    assert "</pre><script>alert(4)</script>" in text
    assert page.text_of("status") == "failed" and summary["error"] in page.text_of("error")
    assert [a["href"] for a in page.find("a") if "txt" in a["href"]] == ["x%26%3Cy%3E.txt"]


def test_figures_in_order_and_animation_linked(tmp_path):
    """The run's figures in their order, then the other PNGs by name; an animation is a
    relative link, not inlined; a file that is not a PNG is said, not shown."""
    out = _folder(tmp_path / "run", {"case": "c", "status": "ok", "formulation": "SS"})
    for name in ("zzz.png", "uplift.png", "aaa.png", "psd.png", "contact_force.png"):
        _png(out / name)
    (out / "broken.png").write_bytes(b"not a png")
    (out / "animation.gif").write_bytes(b"GIF89a")
    (out / "animation.mp4").write_bytes(b"\0\0\0\x18ftypmp42")
    page = _Page(report.write_run_report(out).read_text(encoding="utf-8"))
    shown = [f["id"][2:] for f in page.find("figure")]
    assert shown == ["contact_force.png", "psd.png", "uplift.png", "aaa.png", "zzz.png"]
    assert len(page.find("img")) == 5
    hrefs = {a["href"] for a in page.find("a")}
    assert {"animation.mp4", "animation.gif"} <= hrefs
    assert "broken.png" in page.all_text() and "is not a PNG" in page.all_text()
    raw = (out / "report.html").read_text(encoding="utf-8")
    assert "data:video" not in raw and "data:image/gif" not in raw


def test_report_is_written_whole_or_not_at_all(tmp_path, monkeypatch):
    """A page that cannot be renamed into place leaves the old page as it was and no
    temporary file."""
    out = _folder(tmp_path / "run", {"case": "c", "status": "ok"})
    (out / "report.html").write_text("old")

    def fail(src, dst):
        raise OSError("no space left on device")

    monkeypatch.setattr(os, "replace", fail)
    with pytest.raises(OSError, match="no space"):
        report.write_run_report(out)
    assert (out / "report.html").read_text() == "old"
    assert not (out / "report.html.tmp").exists()


def test_sweep_report_shows_the_first_rows(tmp_path):
    """A large table: the first 500 rows, a line saying how many there are with a link to
    results.csv, a run's id linked only where its report.html exists, the status counts over
    every row; a stopped sweep's state on top, a long list of values shortened."""
    out = tmp_path / "sweep"
    out.mkdir()
    statuses = ["ok", "failed", "ok", "pending"] * 150
    with open(out / "results.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["run", "run_id", "catenary.speed_kmh", "contact_force.mean", "status", "error"])
        for i, st in enumerate(statuses):
            w.writerow(
                [i, f"run-{i:04d}", 200.0 + i, 100.0 + i / 7, st, "<bad>" * (st == "failed")]
            )
    (out / "run-0002").mkdir()
    (out / "run-0002" / "report.html").write_text("")
    (out / "run-0550").mkdir()  # beyond the rows shown
    (out / "run-0550" / "report.html").write_text("")
    stopped = "interrupted (Ctrl-C): the runs not finished are pending"
    path = report.write_sweep_report(
        out, "big", {"catenary.speed_kmh": [200.0 + i for i in range(600)]}, state=stopped
    )
    page = _Page(path.read_text(encoding="utf-8"))
    assert page.all_text().count("run-0") == 500
    assert "The first 500 of 600 runs" in page.text_of("truncated")
    assert "results.csv" in {a["href"] for a in page.find("a")}
    assert [a["href"] for a in page.find("a") if a.get("class") == "run"] == [
        "run-0002/report.html"
    ]
    counts = page.text_of("counts")
    assert "600 runs" in counts and "300 ok" in counts and "150 failed" in counts
    assert "150 pending" in counts and "0 crashed" in counts
    assert "<bad>" in page.all_text() and "bad" not in {t for t, _ in page.tags}
    assert page.text_of("state") == stopped  # a stopped sweep says so on top
    assert "200, 201, 202, 203, 204, 205, …, 794, 795" in page.all_text()  # 600 values, short


def test_source_commit_only_for_a_checkout(tmp_path):
    """The commit is the checkout's where the package's source is the top of a git work
    tree; a copy of the package inside another checkout (a wheel in a virtual environment
    within a clone) names none."""
    git = shutil.which("git")
    if git is None:
        pytest.skip("no git")
    top = subprocess.run([git, "-C", str(REPO), "rev-parse", "--show-toplevel", "HEAD"],
                         capture_output=True, text=True)  # fmt: skip
    if top.returncode == 0 and Path(top.stdout.split()[0]).resolve() == REPO:
        assert report.source_commit() is not None
        assert report.source_commit().split()[0] == top.stdout.split()[1]
    # the package copied into site-packages of a "virtual environment" inside a checkout
    clone = tmp_path / "clone"
    site = clone / ".venv" / "lib" / "site-packages"
    shutil.copytree(REPO / "master", site / "master", ignore=shutil.ignore_patterns("__pycache__"))
    env = dict(os.environ, GIT_AUTHOR_NAME="t", GIT_AUTHOR_EMAIL="t@t", GIT_COMMITTER_NAME="t",
               GIT_COMMITTER_EMAIL="t@t")  # fmt: skip
    for args in (["init", "-q"], ["add", "."], ["commit", "-qm", "x"]):
        subprocess.run([git, "-C", str(clone), *args], check=True, env=env, capture_output=True)
    probe = subprocess.run(
        [sys.executable, "-c", "from master import report; print(report.source_commit())"],
        cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=str(site)),
        capture_output=True,
        text=True,
    )
    assert probe.returncode == 0, probe.stderr
    assert probe.stdout.strip() == "None"


# --------------------------------------------------------------------------------------------
# Real runs' pages, without a browser
# --------------------------------------------------------------------------------------------
@pytest.mark.fmu
def test_failed_run_report_shows_the_error(all_fmus, tmp_path):
    """A run that fails in the catenary FMU (it blows up: a pantograph pushing with 20 kN) has
    a page that says so above the summary, with the summary's error and the time reached."""
    out = tmp_path / "blowup"
    args = ["run", "thesis-tc2", "--set", "pantograph.static_uplift=20000", "--t-end", "1",
            "--set", "simulation.fields_interval=0", "--out", str(out)]  # fmt: skip
    r = _cli(args, all_fmus, tmp_path)
    assert r.returncode == 1, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed"
    text = (out / "report.html").read_text(encoding="utf-8")
    page = _Page(text)
    assert page.text_of("status") == "failed"
    box = page.text_of("error")
    assert s["error"] in box and f"t = {report.number(s['t_reached'])} s" in box
    assert text.index('id="error"') < text.index('id="summary"')
    assert not (out / "report.html.tmp").exists()


@pytest.mark.fmu
def test_rerun_rewrites_the_report(all_fmus, tmp_path):
    """A case run again into its folder (here without figures and shorter) has a page of the
    new run only: its t_end, no figure of the first run; a stale temporary page goes too."""
    out = tmp_path / "tc1"
    r = _cli(["run", "thesis-tc1", "--t-end", "1.0", "--out", str(out)], all_fmus, tmp_path)
    assert r.returncode == 0, r.stderr
    first = _Page((out / "report.html").read_text(encoding="utf-8"))
    assert len(first.find("img")) == len(list(out.glob("*.png"))) == RUN_FIGURES
    (out / "report.html.tmp").write_text("left by a killed run")
    r = _cli(["run", "thesis-tc1", "--t-end", "0.5", "--out", str(out), "--set",
              "simulation.plots=false"], all_fmus, tmp_path)  # fmt: skip
    assert r.returncode == 0, r.stderr
    page = _Page((out / "report.html").read_text(encoding="utf-8"))
    assert page.find("img") == [] and not list(out.glob("*.png"))
    assert page.text_of("headline")  # the new run's numbers
    assert page.text_of("key:t_end") == "0.5"
    assert not (out / "report.html.tmp").exists()
    s = json.loads((out / "summary.json").read_text())
    assert f"mean {report.number(s['contact_force']['mean'])} N" in page.text_of("headline")


@pytest.mark.fmu
def test_report_failure_does_not_fail_the_run(all_fmus, tmp_path, monkeypatch, caplog):
    """A page that cannot be written: the run is ok, its results are all there, the log and
    summary.json's warnings say that report.html was not written."""
    from master.case import load_case
    from master.run import run_case

    def fail(out):
        raise OSError("no space left on device")

    monkeypatch.setattr(report, "write_run_report", fail)
    out = tmp_path / "run"
    eff = load_case("thesis-tc1", ["simulation.t_end=0.3"])
    with caplog.at_level("WARNING", logger="master"):
        summary = run_case(eff, out, quiet=True, post_workers=False)
    assert summary["status"] == "ok"
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["contact_force"] == summary["contact_force"]
    assert any("report.html not written" in w and "no space" in w for w in s["warnings"])
    assert any("report.html not written" in r.getMessage() for r in caplog.records)
    assert not (out / "report.html").exists() and not (out / "report.html.tmp").exists()
    assert (out / "timeseries.csv").exists() and (out / "contact_force.png").exists()


# --------------------------------------------------------------------------------------------
# In a browser
# --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def browser(system_package):
    """Chromium through Playwright: the system's ``chromium`` (Playwright's own download is
    never used)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (the test extra: pip install -e '.[test]')")
    exe = system_package("chromium")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        yield b
        b.close()


class _Visit:
    """A page opened in a fresh browser context: its console messages, page errors, every
    request it made (aborted where not ``file:`` or ``data:``), its images' state, its text
    and a full-page screenshot."""

    def __init__(self, browser, path: Path, shot: Path):
        self.requests: list[str] = []
        self.console: list[tuple[str, str]] = []
        self.errors: list[str] = []
        ctx = browser.new_context(viewport={"width": 1100, "height": 900})

        def route(r):
            self.requests.append(r.request.url)
            if r.request.url.startswith(("file:", "data:")):
                r.continue_()
            else:
                r.abort()

        ctx.route("**/*", route)
        page = ctx.new_page()
        page.on("request", lambda req: self.requests.append(req.url))
        page.on("console", lambda m: self.console.append((m.type, m.text)))
        page.on("pageerror", lambda e: self.errors.append(str(e)))
        page.goto(path.as_uri(), wait_until="load")
        self.images = page.eval_on_selector_all(
            "img", "els => els.map(e => [e.complete, e.naturalWidth, e.src.slice(0, 22)])"
        )
        self.text = page.inner_text("body")
        self.page, self.ctx = page, ctx
        page.screenshot(path=str(shot), full_page=True)
        self.shot = shot

    def cell(self, key: str) -> str:
        return self.page.inner_text(f'[data-key="{key}"]')

    def close(self):
        self.ctx.close()

    def check(self, n_images: int) -> None:
        """Every image decoded (and ``n_images`` of them, all inlined), no console error,
        no page error, no request but to the page's own file and data URIs, a screenshot
        that shows something."""
        assert len(self.images) == n_images
        assert all(done and width > 0 for done, width, _ in self.images), self.images
        assert all(src == "data:image/png;base64," for *_, src in self.images)
        assert [m for m in self.console if m[0] == "error"] == [] and self.errors == []
        assert self.requests and all(u.startswith(("file:", "data:")) for u in self.requests)
        _check_screenshot(self.shot)


def _check_screenshot(path: Path) -> None:
    """A PNG of the whole page: taller than the window, with drawn content (not one colour)."""
    data = path.read_bytes()
    assert data.startswith(report.PNG_SIGNATURE) and len(data) > 20_000
    width, height = struct.unpack(">II", data[16:24])
    assert width == 1100 and height > 900
    from matplotlib.image import imread

    pixels = imread(path)[..., :3]
    assert pixels.std() > 0.05
    assert (pixels.min(axis=2) < 0.5).mean() > 0.005  # dark pixels: text and curves


@pytest.fixture(scope="module")
def tc1_run(tmp_path_factory, all_fmus):
    """A short run of test case 1 that passes a mast (all RUN_FIGURES figures)."""
    base = tmp_path_factory.mktemp("report-run")
    out = base / "tc1"
    r = _cli(["run", "thesis-tc1", "--t-end", "1.0", "--out", str(out)], all_fmus, base)
    assert r.returncode == 0, r.stderr
    return out


@pytest.mark.fmu
def test_run_report_in_a_browser(browser, tc1_run, tmp_path):
    """The run's page in Chromium: every figure of the folder decoded, nothing but the page
    itself fetched, no error; the case, the status and the summary's numbers are there."""
    out = tc1_run
    s = json.loads((out / "summary.json").read_text())
    n_png = len(list(out.glob("*.png")))
    assert n_png == RUN_FIGURES
    visit = _Visit(browser, out / "report.html", tmp_path / "report.png")
    try:
        visit.check(n_png)
        assert f"Run report: {s['case']}" in visit.text
        assert visit.page.inner_text("#status") == "ok"
        cf = s["contact_force"]
        for key in ("mean", "std", "stat_max", "stat_min", "max", "min", "loss_percent"):
            assert report.number(cf[key]) in visit.text
            assert float(visit.cell(f"contact_force.{key}")) == pytest.approx(cf[key], rel=1e-5)
        assert float(visit.cell("uplift_at_support_max_mm")) == pytest.approx(
            s["uplift_at_support_max_mm"], rel=1e-5
        )
        assert float(visit.cell("head_displacement.mean")) == pytest.approx(
            s["head_displacement"]["mean"], rel=1e-5
        )
        assert int(visit.cell("steps")) == s["steps"]
        assert (out / "case.toml").read_text().strip().splitlines()[0] in visit.text
        assert f"pantocat {s['pantocat_version']}" in visit.text
    finally:
        visit.close()


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory, all_fmus):
    """A sweep of two short runs of test case 2 on one local worker."""
    from master.sweep import load_sweep, run_sweep

    base = tmp_path_factory.mktemp("report-sweep")
    (base / "tiny.toml").write_text(
        'name = "tiny"\nbase = "thesis-tc2"\nmode = "zip"\n[parameters]\n'
        "catenary.speed_kmh = [200.0, 250.0]\n[overrides]\nsimulation.t_end = 0.35\n"
        "simulation.fields_interval = 0\n"
    )
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PANTOCAT_FMU_DIR", str(all_fmus))
        res = run_sweep(load_sweep(base / "tiny.toml"), base / "out", workers=1, progress=False)
    assert (res["ok"], res["failed"]) == (2, 0)
    return base / "out"


@pytest.mark.fmu
def test_sweep_report_in_a_browser(browser, tiny_sweep, tmp_path):
    """The sweep's page in Chromium: its figures decoded, no error, nothing fetched; a row
    per run, each run's link resolving to that run's report.html, which opens cleanly too."""
    out = tiny_sweep
    with open(out / "results.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    n_png = len(list(out.glob("*.png")))
    assert n_png >= 1
    visit = _Visit(browser, out / "report.html", tmp_path / "sweep.png")
    try:
        visit.check(n_png)
        assert "Sweep report: tiny" in visit.text
        assert "2 runs: 2 ok, 0 failed, 0 crashed, 0 pending" in visit.page.inner_text("#counts")
        n_rows = visit.page.eval_on_selector_all("#results-table tbody tr", "els => els.length")
        assert n_rows == len(rows) == 2
        links = visit.page.eval_on_selector_all("a.run", "els => els.map(e => e.href)")
        targets = [Path(unquote(urlparse(u).path)) for u in links]
        assert targets == [out / r["run_id"] / "report.html" for r in rows]
        assert all(t.is_file() for t in targets)
        row = rows[1]
        mean = float(row["contact_force.mean"])
        assert report.number(mean) in visit.text
    finally:
        visit.close()
    run = targets[1].parent
    visit = _Visit(browser, targets[1], tmp_path / "run.png")
    try:
        visit.check(len(list(run.glob("*.png"))))
        s = json.loads((run / "summary.json").read_text())
        assert float(visit.cell("contact_force.mean")) == pytest.approx(mean, rel=1e-5)
        assert s["contact_force"]["mean"] == mean
    finally:
        visit.close()


def test_the_browser_check_sees_what_it_looks_for(browser, tmp_path):
    """The checks themselves, on a page that breaks each rule: a request to the network, an
    image that does not load, a console error and an uncaught exception are all seen."""
    bad = tmp_path / "bad.html"
    bad.write_text(
        '<!DOCTYPE html><html><body><p>x</p><img src="http://127.0.0.1:9/x.png">'
        '<script>console.error("boom"); throw new Error("bad page");</script></body></html>'
    )
    visit = _Visit(browser, bad, tmp_path / "bad.png")
    try:
        assert bad.as_uri() in visit.requests
        assert "http://127.0.0.1:9/x.png" in visit.requests
        assert visit.images == [[True, 0, "http://127.0.0.1:9/x.p"]]
        assert ("error", "boom") in visit.console
        assert any("bad page" in e for e in visit.errors)
        with pytest.raises(AssertionError):
            visit.check(1)
    finally:
        visit.close()
