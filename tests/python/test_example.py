"""docs/examples/python/localize_queries.py, run as a user would: its R.json
equals ugs-loc's."""
import json
import os
import pathlib
import subprocess
import sys

import numpy as np

SOURCE = pathlib.Path(__file__).resolve().parents[2]


def test_example_script_gives_ugs_locs_results(scene, ugs_loc_results, tmp_path):
    out = tmp_path / "results.json"
    run = subprocess.run([sys.executable, str(SOURCE / "docs/examples/python/localize_queries.py"),
                          str(scene / "map.vdb"), str(scene / "queries.json"), str(out)],
                         capture_output=True, text=True, env=os.environ, timeout=600)
    assert run.returncode == 0, run.stderr
    assert run.stdout.count("render error") == 4
    mine = {r["name"]: r for r in json.load(open(out))["results"]}
    assert mine.keys() == ugs_loc_results.keys()
    for name, expected in ugs_loc_results.items():
        assert mine[name]["status"] == expected["status"]
        np.testing.assert_allclose(mine[name]["cam_from_world"]["tvec"], expected["cam_from_world"]["tvec"],
                                   rtol=0, atol=1e-12)
