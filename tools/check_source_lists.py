#!/usr/bin/env python3
"""Every C++ source file of the tree is named by a CMakeLists.txt.

The libraries list their sources (no globbing), so a file left out of a
list is not compiled: a test silently dropped, or dead code that looks
alive. This check fails naming each such file. A file is listed when its
path relative to some CMakeLists.txt's folder (or with a ${CMAKE_SOURCE_DIR}/
prefix, relative to the root) appears in that CMakeLists.txt.
"""
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
FOLDERS = ["formats", "localizer", "mapper", "tests", "tools"]
# Sources built by other means: the fuzz targets are found by tools/fuzz
# (one executable per tests/fuzz/fuzz_*.cc, listed by its CMakeLists).


def listed_names():
    names = set()
    for cmake in ROOT.rglob("CMakeLists.txt"):
        if any(part.startswith("build") for part in cmake.relative_to(ROOT).parts):
            continue
        text = cmake.read_text()
        base = cmake.parent.relative_to(ROOT)
        for token in re.findall(r"[\w${}./+-]+\.cc\b", text):
            if token.startswith("${CMAKE_SOURCE_DIR}/"):
                names.add(pathlib.PurePosixPath(token[len("${CMAKE_SOURCE_DIR}/"):]))
            elif "$" not in token:
                names.add(pathlib.PurePosixPath(base.as_posix()) / token)
    return names


def main():
    listed = listed_names()
    missing = []
    for folder in FOLDERS:
        for source in sorted((ROOT / folder).rglob("*.cc")):
            relative = pathlib.PurePosixPath(source.relative_to(ROOT).as_posix())
            if relative not in listed:
                missing.append(relative)
    for path in missing:
        print(f"{path}: not named by any CMakeLists.txt source list (add it, or delete the file)")
    print(f"check_source_lists: {len(missing)} unlisted of the .cc files under {', '.join(FOLDERS)}")
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
