"""Localizes a Q.json's queries against a map from Python and writes their
R.json: what `ugs-loc --config default --seed 1` does, with the same results.
Also renders the map at each result's pose and prints how well the render
matches the photo where the map covers it.

    python3 localize_queries.py MAP Q.json R.json

(docs/python.md; tests/python/test_example.py runs it.)
"""
import sys
import time

import numpy as np

import ugs


def main(map_path, queries_path, results_path):
    scene_map = ugs.Map(map_path)  # read once: the renders below and the Localizer
    localizer = ugs.Localizer(scene_map)
    options = ugs.LocalizeOptions.named("default")
    options.seed = 1
    results = ugs.ResultSet()
    results.config, results.map, results.seed = "default", map_path, options.seed
    start = time.monotonic()
    entries = []
    for query in ugs.read_queries(queries_path):
        result = localizer.localize(query, options)  # reads, undistorts and refines, as ugs-loc
        entries.append(result.to_query_result(query.name))
        render = scene_map.render(query.camera.without_distortion(), result.cam_from_world)
        covered = render["alpha"] > 0.5
        photo = ugs.read_image(query.image_path)
        error = np.abs(render["rgb"] - photo)[covered].mean() if covered.any() else float("nan")
        line = f"{query.name}: {result.status}, {result.num_inliers} inliers, render error {error:.3f}"
        if result.covariance is not None:
            centre_sigma = np.sqrt(np.trace(result.covariance[3:, 3:]))
            line += f", centre sigma {100 * centre_sigma:.2f} cm"
        print(line + (f" ({result.reason})" if result.reason else ""))
    results.results = entries
    results.total_seconds = time.monotonic() - start
    ugs.write_results(results_path, results)


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
