"""Exits 1 unless two R.json files give every query the same status, pose
source, inliers and pose (to 1e-12): the same code on the same input.

    same_results.py EXPECTED.json ACTUAL.json
"""
import json
import sys


def by_name(path):
    results = json.load(open(path))["results"]
    return {r["name"]: r for r in results}


def main(expected_path, actual_path):
    expected, actual = by_name(expected_path), by_name(actual_path)
    if expected.keys() != actual.keys():
        print(f"queries differ: {sorted(expected)} against {sorted(actual)}")
        return 1
    failures = []
    for name, e in expected.items():
        a = actual[name]
        for key in ("status", "pose_source", "num_inliers", "reason"):
            if e.get(key) != a.get(key):
                failures.append(f"{name}: {key} {e.get(key)!r} against {a.get(key)!r}")
        for key in ("qvec", "tvec"):
            worst = max(abs(x - y) for x, y in zip(e["cam_from_world"][key], a["cam_from_world"][key]))
            if worst > 1e-12:
                failures.append(f"{name}: {key} differs by {worst:g}")
    for line in failures:
        print(line)
    print(f"{len(expected)} queries, {len(failures)} differences")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
