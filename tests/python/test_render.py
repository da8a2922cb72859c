"""Maps and their renders as numpy arrays."""
import numpy as np
import pytest

import ugs


@pytest.fixture(scope="module")
def baked(scene):
    return ugs.Map(str(scene / "map.vdb"))


@pytest.fixture(scope="module")
def view(scene):
    query = ugs.read_queries(str(scene / "queries.json"))[0]
    return query.camera, query.ground_truth, query.image_path


def test_map_properties(baked, scene):
    assert baked.kind == "gaussians" and baked.num_elements > 1000
    assert baked.has_uncertainty and baked.has_retrieval_index
    assert baked.uncertainty.shape == (baked.num_elements,) and np.isfinite(baked.uncertainty).all()
    flat = ugs.Map(str(scene / "scene" / "map.ply"))
    assert not flat.has_uncertainty and flat.uncertainty.shape == (0,)


def test_render_arrays(baked, view):
    camera, cam_from_world, _ = view
    out = baked.render(camera, cam_from_world)
    assert out["rgb"].shape == (240, 320, 3) and out["rgb"].dtype == np.float32
    for key in ("alpha", "depth", "depth_median", "uncertainty"):
        assert out[key].shape == (240, 320) and out[key].dtype == np.float32, key
    assert 0.0 <= out["alpha"].min() and out["alpha"].max() <= 1.0 + 1e-6
    covered = out["alpha"] > 0.5
    assert covered.mean() > 0.5
    assert (out["depth"][covered] > 0).all() and (out["depth_median"][covered] > 0).all()
    assert np.isfinite(out["uncertainty"]).all() and (out["uncertainty"] >= 0).all()
    assert out["uncertainty"][covered].max() > 0


def test_render_of_the_clean_map_is_the_photo(scene, view):
    # The built-in scene's query photos are renders of its clean map (PNG, 8 bits).
    camera, cam_from_world, image_path = view
    out = ugs.Map(str(scene / "scene" / "map.ply")).render(camera, cam_from_world)
    assert out["uncertainty"] is None
    photo = ugs.read_image(image_path)
    assert np.abs(out["rgb"] - photo).mean() < 2.0 / 255


def test_render_threads_give_the_same_image(baked, view):
    camera, cam_from_world, _ = view
    one = baked.render(camera, cam_from_world, num_threads=1)
    two = baked.render(camera, cam_from_world, num_threads=2)
    for key in ("rgb", "alpha", "depth", "uncertainty"):
        np.testing.assert_array_equal(one[key], two[key])


def test_render_refuses_what_it_cannot_render(baked, view, tmp_path):
    camera, cam_from_world, _ = view
    distorted = ugs.Camera(camera.width, camera.height, camera.fx, camera.fy, camera.cx, camera.cy,
                           distortion=(0.1, 0, 0, 0, 0))
    with pytest.raises(ValueError, match="without_distortion"):
        baked.render(distorted, cam_from_world)
    baked.render(distorted.without_distortion(), cam_from_world)
    with pytest.raises(ValueError, match="paper"):
        baked.render(camera, cam_from_world, uncertainty="median")
    with pytest.raises(ugs.FormatError, match="no_map.vdb"):
        ugs.Map(str(tmp_path / "no_map.vdb"))
    (tmp_path / "junk.ply").write_text("ply\nformat ascii 1.0\nelement vertex 2\nend_header\n")
    with pytest.raises(ugs.FormatError, match="junk.ply"):
        ugs.Map(str(tmp_path / "junk.ply"))
