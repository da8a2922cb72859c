"""Cameras, poses, images, Q.json and R.json from Python."""
import json
import re

import numpy as np
import pytest

import ugs


def test_version_is_the_projects():
    assert re.fullmatch(r"\d+\.\d+\.\d+", ugs.__version__)


def test_queries_read_and_round_trip(scene, tmp_path):
    queries = ugs.read_queries(str(scene / "queries.json"))
    assert len(queries) == 4
    assert [len(q.priors) for q in queries] == [1, 1, 1, 0]
    assert queries[0].camera.width == 320 and queries[0].camera.height == 240
    assert queries[0].ground_truth is not None
    ugs.write_queries(str(tmp_path / "q.json"), queries)
    again = ugs.read_queries(str(tmp_path / "q.json"))
    assert [q.name for q in again] == [q.name for q in queries]
    for a, b in zip(again, queries):
        assert a.image_path == b.image_path
        if b.priors:
            np.testing.assert_allclose(a.priors[0].cam_from_world.tvec, b.priors[0].cam_from_world.tvec, atol=1e-12)


def test_results_read_and_round_trip(scene, tmp_path):
    results = ugs.read_results(str(scene / "results_ugs_loc.json"))
    assert results.seed == 1 and len(results.results) == 4
    assert {r.status for r in results.results} <= {"ok", "low_confidence", "failed"}
    ugs.write_results(str(tmp_path / "r.json"), results)
    again = ugs.read_results(str(tmp_path / "r.json"))
    for a, b in zip(again.results, results.results):
        assert (a.name, a.status, a.num_inliers) == (b.name, b.status, b.num_inliers)
        np.testing.assert_allclose(a.cam_from_world.qvec, b.cam_from_world.qvec, atol=1e-12)


def test_malformed_query_file_names_file_and_field(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"format": "ugs-queries", "version": 1, "queries": [{"name": "q", "image": 3}]}))
    with pytest.raises(ugs.FormatError) as error:
        ugs.read_queries(str(path))
    assert str(path) in str(error.value) and "image" in str(error.value)
    assert issubclass(ugs.FormatError, ValueError)
    with pytest.raises(ugs.FormatError, match="missing.json"):
        ugs.read_results(str(tmp_path / "missing.json"))


def test_pose_conversions():
    pose = ugs.Rigid3d(qvec=[0.9, 0.1, -0.3, 0.2] / np.linalg.norm([0.9, 0.1, -0.3, 0.2]), tvec=[1.0, -2.0, 0.5])
    m = pose.matrix()
    np.testing.assert_allclose(m[:3, :3], pose.rotation_matrix())
    back = ugs.Rigid3d.from_matrix(m)
    np.testing.assert_allclose(back.matrix(), m, atol=1e-12)
    np.testing.assert_allclose((pose * pose.inverse()).matrix(), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(pose * pose.centre_in_world(), np.zeros(3), atol=1e-12)
    with pytest.raises(ValueError, match="norm"):
        ugs.Rigid3d(qvec=[2.0, 0, 0, 0], tvec=[0, 0, 0])
    with pytest.raises(ValueError, match="rigid"):
        ugs.Rigid3d.from_matrix(np.diag([2.0, 1.0, 1.0, 1.0]))


def test_camera_is_validated():
    camera = ugs.Camera(320, 240, 300.0, 300.0, 159.5, 119.5)
    np.testing.assert_allclose(camera.K(), [[300, 0, 159.5], [0, 300, 119.5], [0, 0, 1]])
    with pytest.raises(ValueError, match="f"):
        ugs.Camera(320, 240, 0.0, 300.0, 159.5, 119.5)
    rational = ugs.Camera(320, 240, 300.0, 300.0, 159.5, 119.5, distortion=(0.1, 0.01, 0, 0, 0, 0.05, 0, 0))
    assert rational.distortion == [0.1, 0.01, 0, 0, 0, 0.05, 0, 0]
    fisheye = ugs.Camera(320, 240, 300.0, 300.0, 159.5, 119.5, distortion=(0.1, 0.01, 0, 0),
                         distortion_model="fisheye")
    assert fisheye.distortion_model == "fisheye" and fisheye.distortion == [0.1, 0.01, 0, 0]
    assert fisheye.without_distortion().distortion_model == "radial-tangential"
    with pytest.raises(ValueError, match="fisheye takes"):
        ugs.Camera(320, 240, 300.0, 300.0, 159.5, 119.5, distortion=(0.1, 0, 0, 0, 0), distortion_model="fisheye")
    with pytest.raises(ValueError, match="distortion_model"):
        ugs.Camera(320, 240, 300.0, 300.0, 159.5, 119.5, distortion_model="kannala")


def test_read_image(scene):
    query = ugs.read_queries(str(scene / "queries.json"))[0]
    image = ugs.read_image(query.image_path)
    assert image.dtype == np.float32 and image.shape == (240, 320, 3)
    assert 0.0 <= image.min() and image.max() <= 1.0
    with pytest.raises(ugs.FormatError, match="nothing.png"):
        ugs.read_image(str(scene / "nothing.png"))
