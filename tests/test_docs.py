"""The documentation: generated-block replacement, relative links, README size, no outside
references."""

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]


def _regenerate():
    spec = importlib.util.spec_from_file_location("regenerate", ROOT / "docs" / "regenerate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_block_replacement(tmp_path):
    reg = _regenerate()
    page = tmp_path / "page.md"
    page.write_text(
        "# Title\n\nintro\n\n<!-- BEGIN generated: fake -->\nold table\n"
        "<!-- END generated: fake -->\n\n<!-- BEGIN generated: other -->\nkeep\n"
        "<!-- END generated: other -->\nend\n"
    )
    text = page.read_text()
    assert reg.find_blocks(text) == ["fake", "other"]
    new, done = reg.replace_blocks(text, {"fake": lambda: "| a |\n|---|\n| 1 |"})
    assert done == ["fake"]
    assert new == (
        "# Title\n\nintro\n\n<!-- BEGIN generated: fake -->\n| a |\n|---|\n| 1 |\n"
        "<!-- END generated: fake -->\n\n<!-- BEGIN generated: other -->\nkeep\n"
        "<!-- END generated: other -->\nend\n"
    )
    # idempotent, and --only leaves the other blocks alone
    assert reg.replace_blocks(new, {"fake": lambda: "| a |\n|---|\n| 1 |"})[0] == new
    assert reg.replace_blocks(text, {"fake": lambda: "x"}, only={"other"}) == (text, [])


def test_every_block_is_known():
    reg = _regenerate()
    for path in DOCS:
        for name in reg.find_blocks(path.read_text()):
            assert name in reg.GENERATORS, f"{path.name}: unknown generated block {name!r}"


def test_relative_links_exist():
    link = re.compile(r"\]\(([^)\s]+)\)")
    for path in DOCS:
        for target in link.findall(path.read_text()):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue
            file = target.split("#", 1)[0]
            assert (path.parent / file).exists(), f"{path.name}: broken link {target}"


def test_readme_small_and_self_contained():
    assert (ROOT / "README.md").stat().st_size <= 8192
    for path in DOCS:
        # the maintainers' reference folder beside the repository, which users do not have
        outside = "/".join(("..", "shared"))
        assert outside not in path.read_text(), f"{path.name} cites {outside}"
