#!/usr/bin/env bash
# The ctest fixture of the package and Python tests: the small built-in scene,
# its baked map, four queries (three with a drawn prior, one with none: the
# map's retrieval index) and ugs-loc's R.json for them, the results the
# embedding example and the Python module must reproduce.
#
#   make_scene.sh UGS_MAP UGS_LOC UGS_MAKE_QUERIES OUT_DIR
set -euo pipefail
ugs_map=$1 ugs_loc=$2 make_queries=$3 out=$4
rm -rf "$out"
mkdir -p "$out"
"$ugs_map" synth --small --seed 1 --out "$out/scene" >/dev/null
"$ugs_map" bake --map "$out/scene/map_imperfect.ply" --cameras "$out/scene/train/transforms.json" \
  --out "$out/map.vdb" >/dev/null
"$make_queries" --scene "$out/scene" --errors-from synthetic --seed 1 --out "$out/all_queries.json" >/dev/null
python3 - "$out/all_queries.json" "$out/queries.json" <<'PY'
import json, sys
q = json.load(open(sys.argv[1]))
q["queries"] = q["queries"][:4]
q["queries"][3]["priors"] = []
json.dump(q, open(sys.argv[2], "w"), indent=1)
PY
"$ugs_loc" --map "$out/map.vdb" --queries "$out/queries.json" --config default --seed 1 --quiet \
  --out "$out/results_ugs_loc.json"
