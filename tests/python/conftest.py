"""The fixture scene of tests/package/make_scene.sh (ctest runs it first and
passes its folder in UGS_TEST_SCENE): the small built-in scene, its baked map,
four queries and ugs-loc's results for them."""
import json
import os
import pathlib

import pytest


@pytest.fixture(scope="session")
def scene():
    folder = os.environ.get("UGS_TEST_SCENE")
    if not folder or not (pathlib.Path(folder) / "results_ugs_loc.json").exists():
        pytest.skip("UGS_TEST_SCENE is not a tests/package/make_scene.sh folder (run these tests through ctest)")
    return pathlib.Path(folder)


@pytest.fixture(scope="session")
def ugs_loc_results(scene):
    return {r["name"]: r for r in json.load(open(scene / "results_ugs_loc.json"))["results"]}
