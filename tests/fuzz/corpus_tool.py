#!/usr/bin/env python3
"""Converts between mesh files and fuzz inputs (fuzz/fuzz_input.h: one byte choosing the
extension, then the file's bytes).

  corpus_tool.py to-inputs DIR... OUT_DIR   every mesh file under DIR... -> OUT_DIR/<name>
  corpus_tool.py to-file INPUT OUT_DIR      a fuzz input (e.g. a crasher) -> OUT_DIR/<name>.<ext>
"""
import hashlib
import os
import sys

EXTENSIONS = ["obj", "off", "ply", "stl", "glb", "gltf", "fbx", "dae", "3ds"]


def to_inputs(dirs, out):
    os.makedirs(out, exist_ok=True)
    n = 0
    for d in dirs:
        for root, _, names in os.walk(d):
            for name in sorted(names):
                ext = name.rsplit(".", 1)[-1].lower()
                if ext not in EXTENSIONS:
                    continue
                with open(os.path.join(root, name), "rb") as f:
                    data = bytes([EXTENSIONS.index(ext)]) + f.read()
                with open(os.path.join(out, name), "wb") as f:
                    f.write(data)
                n += 1
    print("%d fuzz inputs in %s" % (n, out))


def to_file(path, out):
    with open(path, "rb") as f:
        data = f.read()
    if not data:
        sys.exit("empty input")
    os.makedirs(out, exist_ok=True)
    ext = EXTENSIONS[data[0] % len(EXTENSIONS)]
    name = "crash-%s.%s" % (hashlib.sha1(data).hexdigest()[:12], ext)
    with open(os.path.join(out, name), "wb") as f:
        f.write(data[1:])
    print(os.path.join(out, name))


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "to-inputs":
        to_inputs(sys.argv[2:-1], sys.argv[-1])
    elif len(sys.argv) == 4 and sys.argv[1] == "to-file":
        to_file(sys.argv[2], sys.argv[3])
    else:
        sys.exit(__doc__)
