#!/usr/bin/env bash
# The installed package, as an embedder meets it: `cmake --install` into a
# fresh prefix, then the docs' embedding example (docs/examples/embedding)
# configured and built out of tree against it, with the compiler's default
# flags (no -march=native), and run on the fixture's queries: its R.json
# must equal ugs-loc's.
#
# With PYTHON, also the installed Python module, imported from the prefix.
#
#   install_test.sh BUILD_DIR SOURCE_DIR WORK_DIR SCENE_DIR VERSION [PYTHON]
set -euo pipefail
build=$1 source=$2 work=$3 scene=$4 version=$5 python=${6:-}
fail() { echo "install_test: $*" >&2; exit 1; }

rm -rf "$work"
mkdir -p "$work"
prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" >"$work/install.log"

for file in bin/ugs-loc bin/ugs-map lib/libugs_formats.so lib/libugs_localizer.so include/ugs/localizer.h \
            include/ugs/version.h include/ugs/render/rasterizer.h lib/cmake/ugs/ugsConfig.cmake \
            lib/cmake/ugs/ugsConfigVersion.cmake lib/cmake/ugs/ugsTargets.cmake; do
  [[ -e "$prefix/$file" ]] || fail "$file is not installed"
done
[[ "$("$prefix/bin/ugs-loc" version)" == "ugs-loc $version "* ]] || fail "ugs-loc version does not print $version"
[[ "$("$prefix/bin/ugs-map" version)" == "ugs-map $version" ]] || fail "ugs-map version does not print $version"

# The targets' interface carries Eigen only: no OpenCV, OpenVDB, TBB, Ceres.
if grep -nE "opencv|OpenVDB|TBB::|Ceres|OpenEXR|zstd|libzip" "$prefix"/lib/cmake/ugs/ugsTargets*.cmake; then
  fail "the exported targets name a private dependency (above)"
fi
# One copy of the formats code: libugs_localizer takes it from libugs_formats.
# (nm's output in variables: grep -q would close the pipe under pipefail.)
localizer_symbols=$(nm -D --defined-only "$prefix/lib/libugs_localizer.so")
formats_symbols=$(nm -D --defined-only "$prefix/lib/libugs_formats.so")
if grep -q ReadQueries <<<"$localizer_symbols"; then
  fail "libugs_localizer.so defines ReadQueries: a second copy of libugs_formats"
fi
grep -q ReadQueries <<<"$formats_symbols" || fail "libugs_formats.so does not define ReadQueries"
grep -q LocalizeQuery <<<"$localizer_symbols" || fail "libugs_localizer.so does not define LocalizeQuery"

# Out of tree, against the package only (CMAKE_PREFIX_PATH), default flags.
cmake -S "$source/docs/examples/embedding" -B "$work/example" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$prefix" >"$work/example_configure.log" || { cat "$work/example_configure.log"; fail "configure"; }
cmake --build "$work/example" >"$work/example_build.log" || { cat "$work/example_build.log"; fail "build"; }

"$work/example/localize_queries" "$scene/map.vdb" "$scene/queries.json" "$work/results_example.json"
python3 "$source/tests/package/same_results.py" "$scene/results_ugs_loc.json" "$work/results_example.json" ||
  fail "the example's results differ from ugs-loc's"

if [[ -n "$python" ]]; then
  PYTHONPATH="$prefix/lib/python3/dist-packages" "$python" -c "
import sys, ugs
assert ugs.__file__.startswith('$prefix'), ugs.__file__
assert ugs.__version__ == '$version', ugs.__version__
assert ugs.Map('$scene/map.vdb').has_uncertainty
" || fail "the installed Python module does not import from $prefix/lib/python3/dist-packages"
fi

# A version the package is not: refused by its version file.
mkdir -p "$work/too_new"
printf 'cmake_minimum_required(VERSION 3.22)\nproject(p LANGUAGES CXX)\nfind_package(ugs 9.0 REQUIRED)\n' \
  >"$work/too_new/CMakeLists.txt"
if cmake -S "$work/too_new" -B "$work/too_new/build" -DCMAKE_PREFIX_PATH="$prefix" >"$work/too_new.log" 2>&1; then
  fail "find_package(ugs 9.0) succeeded against $version"
fi
echo "install_test: installed, built the example out of tree, same results as ugs-loc"
