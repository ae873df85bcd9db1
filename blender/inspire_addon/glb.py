"""A minimal binary glTF (GLB) writer and reader for triangle meshes: positions and indices
only, one node and mesh per part, no materials. Plain Python, no Blender: the add-on sends
the selection with write_glb, the headless test reads the server's mock-up export with
read_glb. Coordinates are as given (glTF is Y-up; the add-on converts from Blender's Z-up)."""

import json
import struct


def _pad(b, fill=b"\0"):
    return b + fill * ((4 - len(b) % 4) % 4)


def write_glb(parts):
    """parts: [(name, vertices [(x, y, z)], triangles [(a, b, c)])] -> GLB bytes."""
    buf = bytearray()
    views, accessors, meshes, nodes = [], [], [], []
    for name, verts, tris in parts:
        if not verts or not tris:
            continue
        pos = struct.pack(f"<{3 * len(verts)}f", *[c for v in verts for c in v])
        idx = struct.pack(f"<{3 * len(tris)}I", *[i for t in tris for i in t])
        lo = [min(v[k] for v in verts) for k in range(3)]
        hi = [max(v[k] for v in verts) for k in range(3)]
        views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": len(pos), "target": 34962})
        buf += pos
        views.append({"buffer": 0, "byteOffset": len(buf), "byteLength": len(idx), "target": 34963})
        buf += idx
        accessors.append({"bufferView": len(views) - 2, "componentType": 5126, "count": len(verts), "type": "VEC3",
                          "min": lo, "max": hi})
        accessors.append({"bufferView": len(views) - 1, "componentType": 5125, "count": 3 * len(tris), "type": "SCALAR"})
        meshes.append({"name": name, "primitives": [{"attributes": {"POSITION": len(accessors) - 2},
                                                     "indices": len(accessors) - 1}]})
        nodes.append({"name": name, "mesh": len(meshes) - 1})
    doc = {"asset": {"version": "2.0", "generator": "Inspire Blender add-on"},
           "buffers": [{"byteLength": len(buf)}], "bufferViews": views, "accessors": accessors,
           "meshes": meshes, "nodes": nodes, "scenes": [{"nodes": list(range(len(nodes)))}], "scene": 0}
    js = _pad(json.dumps(doc).encode(), b" ")
    bin_ = _pad(bytes(buf))
    total = 12 + 8 + len(js) + 8 + len(bin_)
    return (struct.pack("<III", 0x46546C67, 2, total) + struct.pack("<II", len(js), 0x4E4F534A) + js +
            struct.pack("<II", len(bin_), 0x004E4942) + bin_)


def _mat_mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def _node_matrix(n):
    if "matrix" in n:
        m = n["matrix"]  # column-major
        return [[m[c * 4 + r] for c in range(4)] for r in range(4)]
    t = n.get("translation", [0, 0, 0])
    x, y, z, w = n.get("rotation", [0, 0, 0, 1])
    s = n.get("scale", [1, 1, 1])
    r = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    return [[r[i][0] * s[0], r[i][1] * s[1], r[i][2] * s[2], t[i]] for i in range(3)] + [[0, 0, 0, 1]]


def read_glb(data):
    """GLB bytes -> {node name: [world-space (x, y, z) of every vertex of its meshes]} for
    float positions (no sparse accessors, no Draco)."""
    magic, _, _ = struct.unpack_from("<III", data, 0)
    if magic != 0x46546C67:
        raise ValueError("not a GLB file")
    off, doc, bin_ = 12, None, b""
    while off + 8 <= len(data):
        n, kind = struct.unpack_from("<II", data, off)
        chunk = data[off + 8:off + 8 + n]
        if kind == 0x4E4F534A:
            doc = json.loads(chunk.decode("utf-8"))
        elif kind == 0x004E4942:
            bin_ = chunk
        off += 8 + n
    out = {}

    def positions(acc_index):
        acc = doc["accessors"][acc_index]
        view = doc["bufferViews"][acc["bufferView"]]
        start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
        stride = view.get("byteStride", 12)
        return [struct.unpack_from("<3f", bin_, start + i * stride) for i in range(acc["count"])]

    def visit(i, parent):
        n = doc["nodes"][i]
        m = _mat_mul(parent, _node_matrix(n))
        if "mesh" in n:
            pts = out.setdefault(n.get("name", f"node{i}"), [])
            for prim in doc["meshes"][n["mesh"]]["primitives"]:
                for p in positions(prim["attributes"]["POSITION"]):
                    pts.append(tuple(m[r][0] * p[0] + m[r][1] * p[1] + m[r][2] * p[2] + m[r][3] for r in range(3)))
        for c in n.get("children", []):
            visit(c, m)

    ident = [[1.0 if i == j else 0.0 for j in range(4)] for i in range(4)]
    scene = doc.get("scenes", [{}])[doc.get("scene", 0)]
    for i in scene.get("nodes", []):
        visit(i, ident)
    return out
