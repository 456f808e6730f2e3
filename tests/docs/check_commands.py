#!/usr/bin/env python3
"""Runs the command blocks of the documentation as a reader would, and fails when one breaks.

  tests/docs/check_commands.py SOURCE_DIR BUILD_DIR [--list]

Checked: every ```sh block of README.md, and the ```sh blocks of docs/*.md whose fence follows a
line `<!-- checked -->`. A README block after `<!-- not checked: REASON -->` is left out (the long
top-level commands, package installs, a cluster). Each block runs with bash -euo pipefail in a
scratch copy of the source root: the repository's folders are linked in, build/ is the build
tree (with build/data, the unpacked EvTouch sets), and ../shared is the reference folder
(TAXEL_SHARED_DIR, else SOURCE_DIR/../shared). Without the reference folder the check is skipped
(exit 77) with a message saying where it looked.
"""
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

SKIP = 77
BLOCK_SECONDS = 180


def blocks_of(path, checked_by_default):
    lines = path.read_text().splitlines()
    found, i = [], 0
    while i < len(lines):
        if lines[i].strip() == "```sh":
            before = lines[i - 1].strip() if i > 0 else ""
            end = i + 1
            while end < len(lines) and lines[end].strip() != "```":
                end += 1
            if end == len(lines):
                sys.exit("%s:%d: a ```sh block that is never closed" % (path, i + 1))
            body = "\n".join(lines[i + 1:end])
            wanted = before == "<!-- checked -->" or (checked_by_default and not before.startswith("<!-- not checked:"))
            if wanted:
                found.append((path, i + 1, body))
            i = end
        i += 1
    return found


def scratch_tree(source, build, shared, top):
    repo = top / "repo"
    repo.mkdir()
    for entry in source.iterdir():
        if entry.name in ("build", ".git") or entry.name.startswith("build-") or entry.name == "runs":
            continue
        (repo / entry.name).symlink_to(entry)
    # build/: the build tree's entries, and the EvTouch data unpacked here when the tree has none.
    (repo / "build").mkdir()
    for entry in build.iterdir():
        (repo / "build" / entry.name).symlink_to(entry)
    if not (build / "data" / "Ev-Objects" / "test").is_dir():
        data = repo / "build" / "data"
        if data.is_symlink():
            data.unlink()
        data.mkdir()
        for name in ("Ev-Objects", "Ev-Containers"):
            subprocess.run(["cmake", "-E", "tar", "xf", str(shared / "data" / (name + ".zip"))], cwd=data, check=True)
    (top / "shared").symlink_to(shared)
    return repo


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    source, build = pathlib.Path(sys.argv[1]).resolve(), pathlib.Path(sys.argv[2]).resolve()
    blocks = blocks_of(source / "README.md", True)
    for page in sorted((source / "docs").glob("*.md")):
        blocks += blocks_of(page, False)
    if "--list" in sys.argv:
        for path, line, _ in blocks:
            print("%s:%d" % (path.relative_to(source), line))
        return 0
    shared = pathlib.Path(os.environ.get("TAXEL_SHARED_DIR") or source.parent / "shared").resolve()
    if not (shared / "data" / "Ev-Objects.zip").is_file():
        print("SKIP: the documentation's commands read the reference folder, and %s has no data/Ev-Objects.zip "
              "(set TAXEL_SHARED_DIR)" % shared)
        return SKIP
    if not blocks:
        sys.exit("README.md: expected ```sh command blocks, found none")
    failures = 0
    with tempfile.TemporaryDirectory(prefix="taxel_docs_") as top_name:
        top = pathlib.Path(top_name)
        repo = scratch_tree(source, build, shared, top)
        env = dict(os.environ, TAXEL_SHARED_DIR=str(top / "shared"))
        for path, line, body in blocks:
            where = "%s:%d" % (path.relative_to(source), line)
            start = time.time()
            try:
                result = subprocess.run(["bash", "-euo", "pipefail", "-c", body], cwd=repo, env=env,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=BLOCK_SECONDS)
                code, output = result.returncode, result.stdout.decode(errors="replace")
            except subprocess.TimeoutExpired as e:
                code, output = "timeout", (e.stdout or b"").decode(errors="replace")
            seconds = time.time() - start
            if code == 0:
                print("ok   %s (%.1f s)" % (where, seconds))
            else:
                failures += 1
                print("FAIL %s (exit %s after %.1f s):\n%s\n--- output:\n%s" % (where, code, seconds, body, output[-3000:]))
    print("%d of %d command blocks failed" % (failures, len(blocks)) if failures else "all %d command blocks ran" % len(blocks))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
