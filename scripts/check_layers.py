#!/usr/bin/env python3
"""Fails on an #include that goes up or sideways in musel's layers (docs/architecture.md).

Every source folder belongs to one layer; a file may include its own folder and any folder of
a lower layer, never a folder of its own layer or a higher one. Run from anywhere:

    scripts/check_layers.py            # checks the tree this script is in
    scripts/check_layers.py --root DIR # checks another tree laid out the same way
    scripts/check_layers.py --list     # prints the layers

Exit 0 when every include is allowed, 1 with one line per violation otherwise
(`file:line: folder 'a' includes 'b' (layer N above M)`), 2 on a usage error.
"""
import pathlib
import re
import sys

# Bottom to top. A folder name is its path below include/musel/ or src/; "musel" stands for
# the top-level headers (error.hpp, fwd.hpp), "tools" for the command line and "python" for the
# Python module's bindings (python/src/): front-ends, which include neither each other.
LAYERS = [
    # musel::musel, the generic toolkit
    ["musel"],
    ["util"],
    ["automaton"],
    ["compose", "supcon", "measure", "generate"],
    ["synth"],
    ["policy", "identify"],
    ["learn"],
    ["io"],
    ["dcm", "distributed"],
    # musel::robot, the paper's application
    ["robot/scenario"],
    ["robot/stats"],
    ["robot/sim"],
    ["robot/enki"],
    ["robot/testbed"],
    ["robot/experiment"],
    ["robot/report"],
    # the front-ends
    ["tools", "python"],
]

RANK = {folder: i for i, layer in enumerate(LAYERS) for folder in layer}
PRIVATE_ROOTS = {f.split("/")[0] for f in RANK} - {"musel", "tools", "python"}
INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]([^>"]+)[>"]')


def folder_of_include(target: str):
    """The musel folder an include names, or None for a system or third-party header."""
    if target.startswith("musel/"):
        rest = target[len("musel/"):]
    elif "/" in target and target.split("/")[0] in PRIVATE_ROOTS:
        rest = target  # a private header of src/, included as "folder/file.hpp"
    else:
        return None
    parts = rest.split("/")
    if len(parts) == 1:
        return "musel"
    if parts[0] == "robot" and len(parts) >= 3:
        return "robot/" + parts[1]
    return parts[0]


def folder_of_file(root: pathlib.Path, path: pathlib.Path):
    rel = path.relative_to(root).parts
    if rel[0] in ("tools", "python"):
        return rel[0]
    if rel[0] == "include":
        rel = rel[2:]  # include/musel/...
    elif rel[0] == "src":
        rel = rel[1:]
    else:
        return None
    if len(rel) == 1:
        return "musel"
    if rel[0] == "robot" and len(rel) >= 3:
        return "robot/" + rel[1]
    return rel[0]


def main(argv):
    root = pathlib.Path(__file__).resolve().parent.parent
    args = argv[1:]
    if args == ["--list"]:
        for i, layer in enumerate(LAYERS):
            print(f"{i:2}  {' '.join(layer)}")
        return 0
    if len(args) == 2 and args[0] == "--root" and pathlib.Path(args[1]).is_dir():
        root = pathlib.Path(args[1]).resolve()
    elif args:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    files = sorted(p for d in ("include", "src", "tools", "python") if (root / d).is_dir()
                   for p in (root / d).rglob("*") if p.suffix in {".hpp", ".cpp", ".h"})
    problems = []
    for path in files:
        folder = folder_of_file(root, path)
        if folder not in RANK:
            problems.append(f"{path.relative_to(root)}: folder '{folder}' is in no layer "
                            "(add it to LAYERS in scripts/check_layers.py and docs/architecture.md)")
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            m = INCLUDE.match(line)
            if not m:
                continue
            target = folder_of_include(m.group(1))
            if target is None or target == folder:
                continue
            if target not in RANK:
                problems.append(f"{path.relative_to(root)}:{n}: includes '{m.group(1)}', whose "
                                f"folder '{target}' is in no layer")
            elif RANK[target] >= RANK[folder]:
                how = "sideways (same layer)" if RANK[target] == RANK[folder] else "upward"
                problems.append(f"{path.relative_to(root)}:{n}: folder '{folder}' (layer "
                                f"{RANK[folder]}) includes '{m.group(1)}' of folder '{target}' "
                                f"(layer {RANK[target]}): {how}")
    for p in problems:
        print(p)
    if problems:
        print(f"check_layers: {len(problems)} include(s) break the layering "
              "(docs/architecture.md)", file=sys.stderr)
        return 1
    print(f"check_layers: {len(files)} files, every include goes down the layers")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
