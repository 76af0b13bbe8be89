#!/usr/bin/env python3
"""Checks the include graph against the libraries' declared dependencies.

Every build runs it (the `layering` target of CMakeLists.txt), so an #include that the
CMake dependency lists do not allow fails the build instead of linking by luck.

  --stage=NAME:PUBLIC:PRIVATE  core/NAME is one library; PUBLIC and PRIVATE are
      comma-separated stages it depends on. Its headers may include its own headers and
      those of PUBLIC stages (and what they export publicly, transitively); its sources
      may also include PRIVATE stages (and what those export).
  --forbid=DIR:PREFIX,...      no file under DIR includes a quoted path starting with
      one of the PREFIXes (core knows nothing of gRPC; tests do not include bench/).
"""

import argparse
import os
import re
import sys

INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"')


def parse_stages(specs):
    stages = {}
    for spec in specs:
        name, public, private = (spec.split(":") + ["", ""])[:3]
        stages[name] = (
            [s for s in public.split(",") if s],
            [s for s in private.split(",") if s],
        )
    return stages


def public_closure(stages, roots):
    """The stages reachable from roots through PUBLIC edges, roots included."""
    seen, todo = set(), list(roots)
    while todo:
        stage = todo.pop()
        if stage in seen:
            continue
        seen.add(stage)
        todo.extend(stages.get(stage, ([], []))[0])
    return seen


def includes(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        for number, line in enumerate(f, 1):
            match = INCLUDE.match(line)
            if match:
                yield number, match.group(1)


def source_files(root, folder):
    for directory, _, names in os.walk(os.path.join(root, folder)):
        for name in sorted(names):
            if name.endswith((".h", ".cc")):
                yield os.path.join(directory, name)


def check(root, stages, forbids):
    errors = []
    for stage, (public, private) in sorted(stages.items()):
        header_ok = public_closure(stages, [stage] + public)
        source_ok = public_closure(stages, [stage] + public + private)
        for path in source_files(root, os.path.join("core", stage)):
            allowed = header_ok if path.endswith(".h") else source_ok
            for number, target in includes(path):
                parts = target.split("/")
                if len(parts) < 3 or parts[0] != "core":
                    continue
                if parts[1] not in allowed:
                    kind = "PUBLIC" if path.endswith(".h") else "PUBLIC or PRIVATE"
                    errors.append(
                        f"{os.path.relpath(path, root)}:{number}: includes {target}, "
                        f"but opportune_{stage} does not depend on opportune_{parts[1]} "
                        f"({kind}, core/CMakeLists.txt)")
    for folder, prefixes in forbids:
        for path in source_files(root, folder):
            for number, target in includes(path):
                first = target.split("/")[0]
                if first in prefixes:
                    errors.append(
                        f"{os.path.relpath(path, root)}:{number}: includes {target}; "
                        f"nothing under {folder}/ may include {first}/")
    return errors


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", required=True)
    parser.add_argument("--stage", action="append", default=[])
    parser.add_argument("--forbid", action="append", default=[])
    args = parser.parse_args()
    stages = parse_stages(args.stage)
    unknown = {d for pub, priv in stages.values() for d in pub + priv} - set(stages)
    if unknown:
        print(f"check_layering: unknown stages {sorted(unknown)}", file=sys.stderr)
        return 2
    forbids = []
    for spec in args.forbid:
        folder, prefixes = spec.split(":", 1)
        forbids.append((folder, set(prefixes.split(","))))
    errors = check(args.root, stages, forbids)
    for error in errors:
        print(error, file=sys.stderr)
    return 1 if errors else 0


if __name__ == "__main__":
    sys.exit(main())
