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
