"""A run's pictures come from what the run used (master/pictures/inputs.py, issue 29 class 5).

The problem: ``case.toml`` names files outside the run's folder (a line file and the CSV
tables beside it, a pantograph FMU by path). One edited after the run made ``case.toml`` mean
another line, and ``animate`` filmed it without a word (a folder without its geometry record:
the catenary rebuilt from the edited line). Checked here against the files themselves: the
run records each input file's SHA-256 (``inputs.json``, hashed here with hashlib
independently); ``animate`` refuses, in one line naming the file and writing nothing, a line
file or CSV changed or gone since the run, and a run folder whose ``case.toml`` is empty,
whose geometry record or input record is missing, or whose ``summary.json`` is not JSON.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from master.case import load_case
from tests.cli_helpers import cli_in_process, refused

LINES = Path(__file__).resolve().parents[1] / "fmus" / "catenary" / "lines"


@pytest.fixture(scope="module")
def line_run(all_fmus, tmp_path_factory):
    """A short LS run on a copy of the built-in line ``irregular`` (its TOML and the
    irregularity CSV beside it): (the run's folder, the line's folder)."""
    from master.run import run_case

    lines = tmp_path_factory.mktemp("lines")
    for name in ("irregular.toml", "irregular.csv"):
        shutil.copy(LINES / name, lines / name)
    case = load_case(
        "irregular-ls",
        [
            f'catenary.line_file="{lines / "irregular.toml"}"',
            "simulation.t_end=0.2",
            "simulation.analysis_window=[0.05,0.2]",
            "simulation.fields_interval=0.05",
            "simulation.plots=false",
        ],
    )
    folder = tmp_path_factory.mktemp("run")
    run_case(case, folder, quiet=True, post_workers=False)
    return folder, lines


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.fmu
def test_the_run_records_the_files_it_read(line_run):
    """inputs.json: the line file and its CSV, by the case's key, with their hashes."""
    folder, lines = line_run
    files = json.loads((folder / "inputs.json").read_text())["files"]
    got = {e["key"]: (e["path"], e["sha256"], e["bytes"]) for e in files}
    toml, csv = lines / "irregular.toml", lines / "irregular.csv"
    assert got == {
        "catenary.line_file": (str(toml), _sha(toml), toml.stat().st_size),
        "catenary.line_file.irregularity_csv": (str(csv), _sha(csv), csv.stat().st_size),
    }


def _presag(path: Path) -> None:
    text = path.read_text()
    assert "presag_ratio = 0.001" in text
    path.write_text(text.replace("presag_ratio = 0.001", "presag_ratio = 0.005"))


def _one_more_row(path: Path) -> None:
    path.write_text(path.read_text() + "1e6,0.0\n")


#: an input file changed after the run: (the file, the change, words of the refusal)
CHANGED = {
    "presag": ("irregular.toml", _presag, "has changed since the run"),
    "irregularity-csv": ("irregular.csv", _one_more_row, "has changed since the run"),
    "line-gone": ("irregular.toml", Path.unlink, "is gone since the run"),
}


@pytest.mark.fmu
@pytest.mark.parametrize("kind", CHANGED)
def test_animate_refuses_a_line_file_changed_after_the_run(line_run, tmp_path, kind):
    """The line's presag edited, a row added to its irregularity CSV, the line file removed:
    animate refuses in one line naming that file (was: exit 0 and a film of the edited
    line, or for a removed one a refusal that the line file does not exist), no film; the
    file put back as it was, the film is made."""
    folder, lines = line_run
    name, change, words = CHANGED[kind]
    path = lines / name
    kept = path.read_bytes()
    film = tmp_path / "film.gif"
    args = ["animate", folder, "--out", film, "--dpi", "20"]
    try:
        change(path)
        refused(cli_in_process(args, tmp_path), str(path), words, "run the case again")
        assert list(tmp_path.iterdir()) == []
    finally:
        path.write_bytes(kept)
    r = cli_in_process(args, tmp_path)
    assert r.returncode == 0, r.stderr
    assert film.stat().st_size > 0


def _empty(run: Path, name: str) -> None:
    (run / name).write_text("")


def _gone(run: Path, name: str) -> None:
    (run / name).unlink()


def _not_json(run: Path, name: str) -> None:
    (run / name).write_text('{"status": "ok", ')


#: a damaged run folder: (the file, the damage, words of the refusal)
DAMAGED = {
    "case-toml-empty": ("case.toml", _empty, "is empty"),
    "geometry-missing": ("catenary_geometry.npz", _gone, "is missing"),
    "inputs-missing": ("inputs.json", _gone, "is missing"),
    "inputs-not-json": ("inputs.json", _not_json, "not a record of inputs"),
    "summary-not-json": ("summary.json", _not_json, "not JSON"),
}


@pytest.mark.fmu
@pytest.mark.parametrize("kind", DAMAGED)
def test_animate_of_a_damaged_run_folder_names_the_file(line_run, tmp_path, kind):
    """case.toml empty (was: a film of the default case's catenary), the geometry record
    missing (was: the catenary rebuilt from the line file as it is now), the record of the
    inputs missing or not JSON, summary.json not JSON (was: a line naming no file): one line
    naming the file, no film."""
    name, damage, words = DAMAGED[kind]
    run = tmp_path / "run"
    shutil.copytree(line_run[0], run)
    damage(run, name)
    refused(cli_in_process(["animate", run, "--format", "gif"], tmp_path), str(run / name), words)
    assert not list(run.glob("*animation*"))


def test_input_files_of_a_case(tmp_path):
    """The files a case's run reads: the line file, the supports CSV it names beside it,
    each pantograph FMU given by path (a built-in pantograph: none)."""
    from master.pictures.inputs import input_files

    (tmp_path / "line.toml").write_text('supports_csv = "supports.csv"\n')
    case = load_case(
        "thesis-tc1-ls",
        [f'catenary.line_file="{tmp_path / "line.toml"}"',
         f'pantograph.model="{tmp_path / "pan.fmu"}"'],
    )  # fmt: skip
    assert input_files(case) == [
        ("catenary.line_file", tmp_path / "line.toml"),
        ("catenary.line_file.supports_csv", tmp_path / "supports.csv"),
        ("pantograph.model", tmp_path / "pan.fmu"),
    ]
    assert input_files(load_case("thesis-tc1")) == []
