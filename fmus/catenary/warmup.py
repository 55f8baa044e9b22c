"""Compile (or load from numba's on-disk cache) every catenary kernel once, for ``fmus.build``,
which then ships the cache inside the catenary FMU (:func:`cache_files`).

Apart from :mod:`.kernels` because it builds models (:mod:`.moving`, :mod:`.fixed`), which
import the kernels: in the kernels module it made an import cycle."""

from __future__ import annotations

from .kernels import AVAILABLE, cache_files

__all__ = ["cache_files", "warm_up"]


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel: one small SS model with and
    without the TC3 springs and one LS model, a few steps each. A no-op without numba."""
    if not AVAILABLE:
        return
    from .fixed import LargeScaleCatenary
    from .moving import SmallScaleCatenary
    from .params import CatenaryParams

    for model in (
        SmallScaleCatenary(CatenaryParams(formulation="SS")),
        SmallScaleCatenary(CatenaryParams(boundary="thesis-abc-springs")),
        LargeScaleCatenary(CatenaryParams(formulation="LS", spans=3)),
    ):
        for _ in range(3):
            model.step(model.contact_wire_at_pantograph() + 1e-3)
