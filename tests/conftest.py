"""Shared pytest fixtures.

``built_fmus``: every FMU of ``fmu_src/`` built once per test session into a temporary folder, as
``{model_identifier: Path}``. Builds come from the content-hashed cache (``$ROCKISO_CACHE``, default
``~/.cache/rockiso``), so a session only rebuilds the FMUs whose sources changed.
"""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def built_fmus(tmp_path_factory):
    from rockiso.build import build_all

    return build_all(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def built_fmus_fmi3(tmp_path_factory):
    """The FMI 3.0 variants of the same FMUs (``build_all(fmi=3)``), as ``{model_identifier: Path}``."""
    from rockiso.build import build_all

    return build_all(tmp_path_factory.mktemp("fmus_fmi3"), fmi=3)
