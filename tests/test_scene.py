"""The pictures of a run (master/pictures/scene.py, master/pictures/animate.py): what they draw
is checked against what the FMU itself reported, and the films against an independent reader.

- Every dropper's tension that a picture colours (the catenary's ``droppers_at``, numpy, from a
  ``fields.csv`` row) equals the FMU's own output for the droppers of the span under the
  pantograph at that time (``timeseries.csv``'s ``dropper_k``, the compiled step), and the
  contact wire's uplift at the nearest support and its height at the pantograph equal the
  FMU's outputs: SS and LS, on a periodic line and on one with stitch wires.
- At t = 0 the drawn wires are at rest (no uplift) and the droppers hold their static tension.
- The films: a GIF read back by pillow and an MP4 by ffprobe (ffmpeg's) have one frame per
  fields row at the requested rate; frames differ (the film moves); a film that fails leaves
  the earlier one as it was; bad requests are one line and exit code 2.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from master.case import load_case
from master.files import iter_fields, read_fields, read_timeseries_csv
from tests.cli_helpers import cli_in_process, refused

T_END = 0.4
FIELDS = 0.05
RUNS = {
    "thesis-tc1": [],  # SS, periodic line
    "thesis-tc1-ls": [],  # LS, periodic line
    "stitched": [],  # SS on a described line with stitch wires
    "stitched-ls": [],  # LS, stitch wires
}


@pytest.fixture(scope="module")
def runs(all_fmus, tmp_path_factory):
    """Short runs of each case with wire snapshots every FIELDS s: {case: folder}."""
    from master.run import run_case

    out = {}
    for name, extra in RUNS.items():
        case = load_case(
            name,
            [
                f"simulation.t_end={T_END}",
                f"simulation.fields_interval={FIELDS}",
                f"simulation.analysis_window=[0.1,{T_END}]",
                *extra,
            ],
        )
        folder = tmp_path_factory.mktemp(name)
        run_case(case, folder, quiet=True, post_workers=False)
        out[name] = folder
    return out


def _rows(out: Path) -> int:
    """The fields.csv rows (its lines but the header)."""
    return len((out / "fields.csv").read_text().splitlines()) - 1


def _line_droppers(scene, lo: float, hi: float) -> np.ndarray:
    """The line positions of the droppers in [lo, hi), in order (the case's line)."""
    if scene.stitches or scene.p.described_line is not None or scene.formulation == "LS":
        static = scene.model if scene.formulation == "LS" else scene.model.line_static
        x = np.sort(np.asarray(static.dropper_x))
    else:
        x = lo + np.asarray(scene.p.dropper_positions)
    return x[(x >= lo - 1e-9) & (x < hi - 1e-9)]


def _span_around(scene, x: float) -> tuple[float, float]:
    s = scene.supports(x - 3.0 * scene.span, x + 3.0 * scene.span)
    return float(s[s <= x].max()), float(s[s > x].min())


@pytest.mark.fmu
@pytest.mark.parametrize("name", list(RUNS))
def test_drawn_droppers_and_wires_are_the_fmus(runs, name):
    """Each fields row's view against the FMU's outputs at the same time."""
    from master.pictures.scene import Scene

    out = runs[name]
    scene = Scene.from_run(out)
    ts = read_timeseries_csv(out / "timeseries.csv")
    drop = sorted((k for k in ts if k.startswith("dropper_")), key=lambda k: int(k.split("_")[1]))
    views = list(scene.views(out / "fields.csv"))
    assert len(views) == _rows(out) >= 8  # every 0.05 s (a whole number of steps) from 0
    checked = 0
    for v in views:
        i = int(np.argmin(np.abs(ts["time"] - v.t)))
        assert abs(ts["time"][i] - v.t) < 1e-9
        xp = v.pantographs[0]
        assert ts["pantograph_x"][i] == pytest.approx(xp, abs=1e-9)
        lo, hi = _span_around(scene, xp)
        every = _line_droppers(scene, lo, hi)  # the span's droppers: dropper_1, dropper_2, ...
        fmu = np.array([ts[k][i] for k in drop])
        assert np.all(fmu[every.size :] == 0.0)
        mine = (v.dropper_x >= lo - 1e-9) & (v.dropper_x < hi - 1e-9)  # those in view
        k = np.array([np.argmin(np.abs(every - x)) for x in v.dropper_x[mine]])
        assert k.size >= 5 and np.max(np.abs(every[k] - v.dropper_x[mine])) < 1e-6
        np.testing.assert_allclose(v.tension[mine], fmu[k], rtol=1e-7, atol=1e-6)
        sup = scene.supports(xp - 2 * scene.span, xp + 2 * scene.span)
        nearest = sup[np.argmin(np.abs(sup - xp))]
        assert v.uplift_at(nearest) == pytest.approx(ts["uplift_at_support"][i], abs=1e-9)
        at_head = np.interp(xp, v.x, v.contact)
        assert at_head == pytest.approx(ts["contact_wire_displacement"][i], abs=1e-9)
        checked += 1
    assert checked == len(views)
    if "stitched" in name:  # the stitch wires are drawn, and droppers hang from them
        assert views[-1].stitch_x.size > 0
        on = np.zeros(views[-1].dropper_x.size, dtype=bool)
        for _, _, xl, xr in scene.stitches:
            on |= (views[-1].dropper_x > xl) & (views[-1].dropper_x < xr)
        assert on.any() and np.all(views[-1].tension[on] > 0.0)  # not slack: lifted together


@pytest.mark.fmu
@pytest.mark.parametrize("name", ["thesis-tc1", "stitched-ls"])
def test_at_rest_at_the_start(runs, name):
    """The first row (t = 0): no displacement from rest, the droppers' static tensions."""
    from master.pictures.scene import Scene

    scene = Scene.from_run(runs[name])
    v = next(scene.views(runs[name] / "fields.csv"))
    assert v.t == 0.0
    assert np.max(np.abs(v.uplift)) < 1e-12 and np.max(np.abs(v.carrier_dyn)) < 1e-12
    rest = scene.model.droppers_at(0, v.carrier - v.carrier_dyn, v.contact - v.uplift)[1]
    np.testing.assert_allclose(v.tension, rest, rtol=1e-12, atol=1e-9)
    assert np.all(v.tension > 0.0)
    assert v.tension.max() == pytest.approx(scene.static_tension_max(), rel=1e-9)


@pytest.mark.fmu
def test_run_figures(runs):
    """A run draws its figures, the histogram among them; psd.png marks the case's passing
    frequencies: f_s = v / span (250 km/h over 60 m spans: 1.157 Hz, the thesis's 1.16 Hz)
    and f_d = 9 droppers a span x f_s (10.4 Hz)."""
    from master.pictures.scene import Scene
    from master.run import psd_marks

    out = runs["thesis-tc1"]
    for png in ("contact_force.png", "contact_force_histogram.png", "psd.png", "wires.png",
                "head_displacement.png"):  # fmt: skip
        assert (out / png).stat().st_size > 10_000
    marks = dict(psd_marks(Scene.from_run(out).p))
    f_s = 250 / 3.6 / 60.0
    assert marks["$f_s$"] == pytest.approx(f_s) and round(marks["$f_s$"], 2) == 1.16
    assert marks["$3f_s$"] == pytest.approx(3 * f_s)
    assert marks["$f_d$"] == pytest.approx(9 * f_s) and round(marks["$f_d$"], 1) == 10.4


def test_passing_frequencies_of_unequal_spans():
    """A line of unequal spans: f_s over its mean span, f_d over its droppers per metre."""
    from master.pictures.scene import passing_frequencies
    from master.registry import catenary_values

    _, p = catenary_values(load_case("mixed-spans"))
    spans = [s.length for s in p.line.spans]
    droppers = sum(len(s.droppers) for s in p.line.spans)
    assert len(set(spans)) > 1
    f = passing_frequencies(p)
    assert f["span"] == pytest.approx(p.speed / np.mean(spans))
    assert f["dropper"] == pytest.approx(p.speed * droppers / sum(spans))


@pytest.mark.fmu
def test_fields_file_with_stitch_wires(runs, tmp_path):
    """fields.csv: carrier, contact, then the stitch-wire nodes; a last row cut short (a run
    killed while writing) is left out by the row reader."""
    f = read_fields(runs["stitched-ls"] / "fields.csv")
    assert f.stitch_x.size > 0 and f.stitch.shape == (f.time.size, f.stitch_x.size)
    assert f.carrier.shape == f.contact.shape == (f.time.size, f.x.size)
    lines = (runs["stitched-ls"] / "fields.csv").read_text().splitlines()
    cut = tmp_path / "fields.csv"
    cut.write_text("\n".join(lines[:-1] + [lines[-1][: len(lines[-1]) // 2]]))  # no newline
    rows = list(iter_fields(cut))
    assert len(rows) == f.time.size - 1
    np.testing.assert_array_equal(rows[-1][4], f.stitch[-2])
    bad = tmp_path / "bad.csv"  # a whole row that is not one: named, not skipped
    bad.write_text("\n".join(lines[:3] + [lines[3].replace(",", ",abc,", 1)] + lines[4:]) + "\n")
    with pytest.raises(ValueError, match="line 4 holds a value that is not a number"):
        list(iter_fields(bad))


def _film_frames_gif(path: Path):
    from PIL import Image

    with Image.open(path) as im:
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append((np.asarray(im.convert("RGB")), im.info.get("duration")))
        return frames


@pytest.mark.fmu
@pytest.mark.parametrize("name", ["thesis-tc1", "stitched-ls"])
def test_animate_gif(runs, name, tmp_path):
    """A GIF of one frame per fields row, at the fields' rate (real time: 20 fps), that
    moves; the run's report.html then links it."""
    from master.cli import main

    out = tmp_path / name
    shutil.copytree(runs[name], out)
    assert main(["animate", str(out), "--format", "gif", "--dpi", "40"]) == 0
    frames = _film_frames_gif(out / "animation.gif")
    assert len(frames) == _rows(out)
    assert {d for _, d in frames} == {50}  # ms: 1 / FIELDS frames a second
    assert frames[0][0].shape == (round(8.5 * 40), round(10 * 40), 3)
    assert np.mean(frames[0][0] != frames[-1][0]) > 0.01
    assert not list(out.glob(".animation*"))
    assert 'href="animation.gif"' in (out / "report.html").read_text()  # the page links it


@pytest.mark.fmu
@pytest.mark.system_package("ffmpeg")
def test_animate_mp4(runs, tmp_path):
    """An MP4 through ffmpeg, read back by ffprobe: its frame count, size and rate."""
    from master.cli import main

    out = tmp_path / "r"
    shutil.copytree(runs["thesis-tc1-ls"], out)
    film = tmp_path / "film.mp4"
    assert main(["animate", str(out), "--out", str(film), "--every", "2", "--fps", "5",
                 "--dpi", "40"]) == 0  # fmt: skip
    probe = subprocess.run(
        ["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
         "stream=nb_read_frames,width,height,r_frame_rate", "-of", "json", str(film)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    stream = json.loads(probe.stdout)["streams"][0]
    assert int(stream["nb_read_frames"]) == math.ceil(_rows(out) / 2)
    assert stream["r_frame_rate"] == "5/1"
    assert (stream["width"], stream["height"]) == (400, 340)
    assert not (out / "animation.mp4").exists()  # --out: only there


@pytest.mark.fmu
def test_a_failed_film_leaves_the_earlier_one(runs, tmp_path, monkeypatch):
    """A film that fails midway: the earlier animation.gif is untouched, nothing partial
    stays."""
    from matplotlib.animation import PillowWriter

    from master.pictures.animate import animate

    out = tmp_path / "r"
    shutil.copytree(runs["thesis-tc1"], out)
    (out / "animation.gif").write_bytes(b"the earlier film")
    grabbed = []

    def grab(self, **kwargs):
        grabbed.append(1)
        if len(grabbed) == 3:
            raise RuntimeError("stand-in for a writer failure")

    monkeypatch.setattr(PillowWriter, "grab_frame", grab)
    with pytest.raises(RuntimeError):
        animate(out, fmt="gif", progress=False, dpi=30)
    assert (out / "animation.gif").read_bytes() == b"the earlier film"
    assert sorted(p.name for p in out.iterdir() if "animation" in p.name) == ["animation.gif"]


def _cut(text: str) -> str:
    """``text`` cut in the middle of its fifth line (a run's file cut short)."""
    lines = text.splitlines(keepends=True)
    return "".join(lines[:4]) + lines[4][:10]


def _letters(text: str) -> str:
    """``text``'s header and one row of letters in every column."""
    header = text.splitlines()[0]
    return f"{header}\n{','.join('x' for _ in header.split(','))}\n"


#: damage to a run folder: (the file, what it is made to hold, words of the refusal)
DAMAGED_RUNS = {
    "timeseries-cut-mid-line": ("timeseries.csv", _cut, ["timeseries.csv row 4", "cut short"]),
    "timeseries-empty": ("timeseries.csv", lambda t: "", ["timeseries.csv", "no header"]),
    "timeseries-not-numbers": ("timeseries.csv", _letters, ["timeseries.csv", "not a number"]),
    "timeseries-not-text": ("timeseries.csv", b"\xff\xfe\x00", ["timeseries.csv", "utf-8"]),
    "timeseries-of-something-else": (
        "timeseries.csv",
        lambda t: "x,y\n1,2\n",
        ["no column time, contact_force"],
    ),
    "geometry-empty": ("catenary_geometry.npz", b"", ["catenary_geometry.npz", "not a catenary"]),
    "geometry-not-npz": (
        "catenary_geometry.npz",
        b"PK\x03\x04cut",
        ["catenary_geometry.npz", "not a catenary"],
    ),
}


@pytest.mark.fmu
@pytest.mark.parametrize("kind", DAMAGED_RUNS)
def test_animate_of_a_damaged_run_is_one_line(runs, tmp_path, kind):
    """A run folder whose timeseries.csv is cut mid-line, empty, not numbers, not text or
    another table, or whose geometry record is empty or not one: ``animate`` refuses it in
    one line naming the file (were ValueError, KeyError, EOFError tracebacks), no film."""
    name, damage, words = DAMAGED_RUNS[kind]
    run = tmp_path / "run"
    shutil.copytree(runs["thesis-tc1"], run)
    target = run / name
    data = damage if isinstance(damage, bytes) else damage(target.read_text())
    target.write_bytes(data if isinstance(data, bytes) else data.encode())
    refused(cli_in_process(["animate", run, "--format", "gif"], tmp_path), *words)
    assert not list(run.glob("*animation*"))


@pytest.mark.fmu
@pytest.mark.parametrize("place", ["below-a-file", "proc", "a-folder", "no-folder"])
def test_animate_out_where_it_cannot_be_written_is_one_line(runs, tmp_path, place):
    """``animate --out`` below a file, in /proc (which even root cannot write), a folder, in
    a folder that does not exist: one line before any frame (/proc was a traceback after
    every frame was drawn), nothing written."""
    out = {
        "below-a-file": runs["thesis-tc1"] / "summary.json" / "film.gif",
        "proc": Path("/proc/film.gif"),
        "a-folder": tmp_path,
        "no-folder": tmp_path / "no" / "film.gif",
    }[place]
    words = {"below-a-file": "is a file, not a folder", "proc": "is not writable",
             "a-folder": "is a folder", "no-folder": "does not exist"}[place]  # fmt: skip
    r = cli_in_process(["animate", runs["thesis-tc1"], "--format", "gif", "--out", out], tmp_path)
    refused(r, "--out", words)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.fmu
def test_animate_refuses_bad_requests(runs, tmp_path, monkeypatch, capsys):
    """One line naming the value and the fix, exit code 2, nothing written."""
    from master.cli import main
    from master.pictures import animate

    out = tmp_path / "r"
    shutil.copytree(runs["thesis-tc1"], out)
    no_fields = tmp_path / "nf"
    shutil.copytree(runs["thesis-tc1"], no_fields)
    (no_fields / "fields.csv").unlink()
    edited = tmp_path / "edited"  # the SS run's rows under a case.toml made LS afterwards
    shutil.copytree(runs["thesis-tc1"], edited)
    toml = (edited / "case.toml").read_text()
    assert 'formulation = "SS"' in toml
    (edited / "case.toml").write_text(toml.replace('formulation = "SS"', 'formulation = "LS"'))
    cases = [
        ([str(tmp_path / "missing")], "is not a folder"),
        ([str(tmp_path)], "has no case.toml"),
        ([str(no_fields)], "simulation.fields_interval > 0"),
        ([str(out), "--every", "0"], "--every 0 must be"),
        ([str(out), "--fps", "100"], "--fps 100 must be 1-30"),
        ([str(out), "--from", "5"], "--from/--to"),
        ([str(out), "--format", "gif", "--out", str(out / "x.mp4")], "must end in .gif"),
        ([str(out), "--out", str(tmp_path)], "must end in"),
        ([str(out), "--dpi", "5"], "--dpi 5 must be 20-400"),
        ([str(out), "--width", "0.001"], "must be at least 1 m"),
        ([str(out), "--from", "nan"], "--from nan must be a time"),
        ([str(edited)], "case.toml was changed after the run"),
    ]
    (tmp_path / "film.gif").mkdir()
    assert main(["animate", str(out), "--out", str(tmp_path / "film.gif")]) == 2
    assert "is a folder" in capsys.readouterr().err
    for args, words in cases:
        assert main(["animate", *args]) == 2, args
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1, err
    monkeypatch.setattr(animate, "ffmpeg_available", lambda: False)
    assert main(["animate", str(out), "--format", "mp4"]) == 2
    assert "needs ffmpeg" in capsys.readouterr().err
    assert not [p for p in out.iterdir() if "animation" in p.name]
