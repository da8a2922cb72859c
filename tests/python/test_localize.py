"""The Localizer from Python: the same results as ugs-loc, the GIL released."""
import threading

import numpy as np
import pytest

import ugs


@pytest.fixture(scope="module")
def localizer(scene):
    return ugs.Localizer(str(scene / "map.vdb"))


@pytest.fixture(scope="module")
def queries(scene):
    return ugs.read_queries(str(scene / "queries.json"))


def options():
    o = ugs.LocalizeOptions.named("default")
    o.seed = 1  # as ugs-loc --config default --seed 1 (make_scene.sh)
    return o


def assert_same(result, expected):
    assert result.status == expected["status"], result.reason
    assert result.pose_source == expected["pose_source"]
    assert result.num_inliers == expected["num_inliers"]
    assert result.reason == expected["reason"]
    np.testing.assert_allclose(result.cam_from_world.qvec * np.sign(result.cam_from_world.qvec[0]),
                               expected["cam_from_world"]["qvec"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.cam_from_world.tvec, expected["cam_from_world"]["tvec"], rtol=0, atol=1e-12)


def test_queries_localize_as_with_ugs_loc(localizer, queries, ugs_loc_results):
    statuses = []
    for query in queries:
        result = localizer.localize(query, options())
        assert_same(result, ugs_loc_results[query.name])
        statuses.append(result.status)
    assert statuses.count("ok") >= 3, statuses  # the fixture localizes; a broken one would not


def test_query_without_prior_uses_the_retrieval_index(localizer, queries):
    result = localizer.localize(queries[3], options())
    assert result.prior_index == -1 and result.retrieved_view != ""


def test_refine_from_arrays_equals_localize(localizer, queries):
    query = queries[0]
    expected = localizer.localize(query, options())
    photo = ugs.read_image(query.image_path)
    priors = [p.cam_from_world for p in query.priors]
    from_float = localizer.refine(photo, query.camera, priors, options())
    # The PNG holds 8 bits: rounding recovers its bytes, which convert as ReadImage converts them.
    from_bytes = localizer.refine(np.round(photo * 255).astype(np.uint8), query.camera, priors, options())
    for result in (from_float, from_bytes):
        assert result.status == expected.status and result.num_inliers == expected.num_inliers
        np.testing.assert_array_equal(result.cam_from_world.matrix(), expected.cam_from_world.matrix())


def test_evidence(localizer, queries, ugs_loc_results):
    # The first query ugs-loc localized ok (the fixture's first is at the ok bound's edge).
    query = next(q for q in queries if ugs_loc_results[q.name]["status"] == "ok" and q.priors)
    o = options()
    o.keep_correspondences = True
    result = localizer.refine(ugs.read_image(query.image_path), query.camera,
                              [p.cam_from_world for p in query.priors], o)
    assert result.status == "ok"
    assert 0.9 < result.render_zncc <= 1
    c = result.covariance
    assert c.shape == (6, 6) and np.allclose(c, c.T) and (np.linalg.eigvalsh(c) > 0).all()
    e = result.correspondences
    n = len(e["inlier"])
    assert e["points2D"].shape == (n, 2) and e["points3D_in_world"].shape == (n, 3) and e["uncertainty"].shape == (n,)
    assert int(e["inlier"].sum()) == result.num_inliers
    # Inliers reproject onto their pixels under the returned pose.
    camera, pose = query.camera, result.cam_from_world
    points = np.array([pose * p for p in e["points3D_in_world"][e["inlier"]]])
    pixels = (camera.K() @ (points / points[:, 2:]).T).T[:, :2]
    assert np.median(np.linalg.norm(pixels - e["points2D"][e["inlier"]], axis=1)) < 1.5
    qr = result.to_query_result("q0")
    assert qr.name == "q0" and qr.status == "ok" and qr.covariance is not None
    assert "total" in result.stage_times


def test_refine_releases_the_gil(localizer, queries):
    query = queries[0]
    photo = ugs.read_image(query.image_path)
    priors = [p.cam_from_world for p in query.priors]
    worker = threading.Thread(target=localizer.refine, args=(photo, query.camera, priors, options()))
    spins = 0
    worker.start()
    while worker.is_alive():
        spins += 1
    worker.join()
    # Held for the whole refinement (a second or so), the GIL would leave this
    # loop a handful of turns; released, it spins hundreds of thousands.
    assert spins > 20000, spins


def test_threads_share_a_localizer(localizer, queries):
    expected = [localizer.localize(q, options()) for q in queries[:2]]
    results = [None, None]

    def run(k):
        results[k] = localizer.localize(queries[k], options())

    threads = [threading.Thread(target=run, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(results, expected):
        np.testing.assert_array_equal(a.cam_from_world.matrix(), b.cam_from_world.matrix())


def test_bad_input_fails_the_query_not_the_call(localizer, queries):
    query = queries[0]
    priors = [p.cam_from_world for p in query.priors]
    small = np.zeros((10, 10, 3), np.uint8)
    result = localizer.refine(small, query.camera, priors, options())
    assert result.status == "failed" and "intrinsics do not match" in result.reason
    missing = ugs.Query("gone", "/nonexistent/photo.png", query.camera, query.priors)
    result = localizer.localize(missing, options())
    assert result.status == "failed" and "photo.png" in result.reason
    np.testing.assert_array_equal(result.cam_from_world.matrix(), priors[0].matrix())


def test_bad_arguments_raise(localizer, queries):
    query = queries[0]
    with pytest.raises(ValueError, match="shape"):
        localizer.refine(np.zeros((4, 4, 5), np.uint8), query.camera, [], options())
    with pytest.raises(ValueError, match="dtype"):
        localizer.refine(np.zeros((4, 4, 3), np.int32), query.camera, [], options())
    o = options()
    o.num_particles = 0
    assert "num_particles" in o.validate()
    with pytest.raises(ValueError, match="num_particles"):
        localizer.refine(ugs.read_image(query.image_path), query.camera, [], o)
    with pytest.raises(ValueError):
        ugs.LocalizeOptions.named("no-such-config")
    scaled = options()
    scaled.scale_distances_to_map_units(4.0)  # ugs-loc --units-per-metre 4
    assert scaled.ok_max_centre_sigma == pytest.approx(4 * options().ok_max_centre_sigma)
    scaled.disable_uncertainty_weights()
    assert scaled.beta == 0
    with pytest.raises(ugs.FormatError, match="absent.vdb"):
        ugs.Localizer("/nonexistent/absent.vdb")


def test_iterations_lifting_and_particles_are_settable():
    o = ugs.LocalizeOptions.named("default")
    widths = [it.width for it in o.iterations]
    assert widths == [256, 512] and [it.num_particles for it in o.iterations] == [0, 2]
    iterations = o.iterations
    iterations[1].width = 384
    iterations[1].num_particles = 3
    o.iterations = iterations
    assert o.iterations[1].width == 384 and o.iterations[1].num_particles == 3
    o.set_particles(4)
    assert o.num_particles == 4 and [it.num_particles for it in o.iterations] == [0, 0]
    lifting = o.lifting
    lifting.max_depth_disagreement = 0.1
    o.lifting = lifting
    assert o.lifting.max_depth_disagreement == 0.1 and o.validate() == ""
    o.covariance_inflation = 0
    assert "covariance_inflation" in o.validate()
    o.covariance_inflation = 1
    iterations = o.iterations
    iterations[0].estimator = "opencv-epnp"
    o.iterations = iterations
    assert o.iterations[0].estimator == "opencv-epnp"
    with pytest.raises(ValueError, match="opencv-epnp or upnp"):
        iterations[0].estimator = "p4p"
    o.final_pose = "weighted-mean"
    assert o.final_pose == "weighted-mean"


def test_matcher_options_are_the_localizers(localizer, scene, queries):
    coarse = ugs.Localizer(str(scene / "map.vdb"), sift_upsample_max_width=0, ratio=0.7)
    result = coarse.localize(queries[0], options())
    assert result.status in ("ok", "low_confidence", "failed")
    with pytest.raises(ValueError, match="sift_upsample_max_width"):
        ugs.Localizer(str(scene / "map.vdb"), sift_upsample_max_width=-1)
