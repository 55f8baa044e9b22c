"""What every built FMU carries besides the model: the package's version in its
modelDescription.xml and the repository's LICENSE in documentation/ (fmus/build.py)."""

import zipfile

import pytest

from fmus.build import FMUS, LICENSE
from master import __version__


@pytest.mark.fmu
@pytest.mark.parametrize("name", sorted(FMUS))
def test_fmu_has_the_package_version_and_the_licence(all_fmus, name):
    from fmpy import read_model_description

    path = all_fmus / name
    assert read_model_description(str(path)).version == __version__
    with zipfile.ZipFile(path) as z:
        assert z.read("documentation/LICENSE") == LICENSE.read_bytes()


def test_the_kernel_store_keeps_the_most_recently_used_builds(tmp_path):
    """fmus.build keeps each build's compiled kernels by tag for rebuilds of the same sources;
    every edit is a build of its own, so the store keeps the KEPT_BUILDS most recently used
    folders (by their time of use) and removes the rest, nothing else."""
    import os

    from fmus.build import KEPT_BUILDS, build_tag, prune_kernel_store

    assert len(build_tag(FMUS["catenary.fmu"])) == 12
    folders = []
    for k in range(KEPT_BUILDS + 3):
        folder = tmp_path / f"pantocat_{k:012x}"
        folder.mkdir()
        (folder / "kernels.ss_step-1.py311.nbi").write_bytes(b"x")
        os.utime(folder, (1_000_000 + k, 1_000_000 + k))
        folders.append(folder)
    (tmp_path / "unrelated").mkdir()
    os.utime(folders[0], (2_000_000, 2_000_000))  # the oldest used again: it stays
    removed = prune_kernel_store(tmp_path)
    assert sorted(removed) == folders[1:4]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [folders[0].name, *(f.name for f in folders[4:]), "unrelated"]
    )
