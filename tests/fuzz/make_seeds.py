#!/usr/bin/env python3
"""Writes the fuzz seed corpus: one small valid file of every format load_mesh reads.

Usage: tests/fuzz/make_seeds.py OUT_DIR [INSPIRE_EXE]
A tetrahedron and a quad in every format; with INSPIRE_EXE, an FBX too (through
`inspire segment --out`, i.e. Assimp's exporter). The committed corpus in tests/fuzz/corpus
was made with it; crashers found by `make fuzz` are added beside them by hand.
"""
import base64
import json
import os
import struct
import subprocess
import sys

V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def obj():
    s = "o tetra\n" + "".join("v %g %g %g\n" % v for v in V)
    s += "".join("f %d %d %d\n" % tuple(i + 1 for i in f) for f in F)
    s += "o quad\nv 2 0 0\nv 3 0 0\nv 3 1 0\nv 2 1 0\nf 5 6 7 8\n"
    return s.encode()


def off():
    s = "OFF\n%d %d 0\n" % (len(V), len(F)) + "".join("%g %g %g\n" % v for v in V)
    return (s + "".join("3 %d %d %d\n" % f for f in F)).encode()


def ply_header(fmt):
    return ("ply\nformat %s 1.0\ncomment seed\nelement vertex %d\nproperty float x\nproperty float y\n"
            "property float z\nelement face %d\nproperty list uchar int vertex_indices\nend_header\n"
            % (fmt, len(V), len(F))).encode()


def ply_ascii():
    body = "".join("%g %g %g\n" % v for v in V) + "".join("3 %d %d %d\n" % f for f in F)
    return ply_header("ascii") + body.encode()


def ply_binary(little):
    e = "<" if little else ">"
    # The first coordinate's first byte is 0x0A (a newline): a reader that skips whitespace
    # after end_header reads the file shifted.
    verts = [(struct.unpack(e + "f", (b"\x0a\x00\x00\x00" if little else b"\x0a\x00\x00\x00"))[0], 0, 0)] + V[1:]
    body = b"".join(struct.pack(e + "fff", *v) for v in verts)
    body += b"".join(struct.pack(e + "Biii", 3, *f) for f in F)
    return ply_header("binary_little_endian" if little else "binary_big_endian") + body


def stl_ascii():
    s = "solid t\n"
    for f in F:
        s += "facet normal 0 0 0\nouter loop\n" + "".join("vertex %g %g %g\n" % V[i] for i in f)
        s += "endloop\nendfacet\n"
    return (s + "endsolid t\n").encode()


def stl_binary():
    out = b"binary stl seed".ljust(80, b" ") + struct.pack("<I", len(F))
    for f in F:
        out += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *V[i]) for i in f) + b"\0\0"
    return out


def gltf_parts():
    pos = b"".join(struct.pack("<3f", *v) for v in V)
    idx = b"".join(struct.pack("<3H", *f) for f in F)
    buf = pos + idx
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "tetra"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(buf)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(pos)},
                        {"buffer": 0, "byteOffset": len(pos), "byteLength": len(idx)}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 1]},
                      {"bufferView": 1, "componentType": 5123, "count": 12, "type": "SCALAR"}],
    }
    return doc, buf


def glb():
    doc, buf = gltf_parts()
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    buf += b"\0" * (-len(buf) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(buf), 0x004E4942) + buf
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def gltf_embedded():
    doc, buf = gltf_parts()
    doc["buffers"][0]["uri"] = "data:application/octet-stream;base64," + base64.b64encode(buf).decode()
    return json.dumps(doc).encode()


def dae():
    pos = " ".join("%g %g %g" % v for v in V)
    tris = " ".join("%d %d %d" % f for f in F)
    return ("""<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
 <asset><unit name="meter" meter="1"/><up_axis>Y_UP</up_axis></asset>
 <library_geometries><geometry id="g" name="tetra"><mesh>
  <source id="p"><float_array id="pa" count="12">%s</float_array>
   <technique_common><accessor source="#pa" count="4" stride="3">
    <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
   </accessor></technique_common></source>
  <vertices id="v"><input semantic="POSITION" source="#p"/></vertices>
  <triangles count="4"><input semantic="VERTEX" source="#v" offset="0"/><p>%s</p></triangles>
 </mesh></geometry></library_geometries>
 <library_visual_scenes><visual_scene id="s"><node name="tetra">
  <instance_geometry url="#g"/></node></visual_scene></library_visual_scenes>
 <scene><instance_visual_scene url="#s"/></scene>
</COLLADA>
""" % (pos, tris)).encode()


def chunk(cid, payload):
    return struct.pack("<HI", cid, 6 + len(payload)) + payload


def three_ds():
    verts = chunk(0x4110, struct.pack("<H", len(V)) + b"".join(struct.pack("<3f", *v) for v in V))
    faces = chunk(0x4120, struct.pack("<H", len(F)) + b"".join(struct.pack("<4H", *f, 0) for f in F))
    trimesh = chunk(0x4100, verts + faces)
    obj_ = chunk(0x4000, b"tetra\0" + trimesh)
    editor = chunk(0x3D3D, chunk(0x3D3E, struct.pack("<I", 3)) + obj_)
    return chunk(0x4D4D, chunk(0x0002, struct.pack("<I", 3)) + editor)


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    files = {
        "tetra.obj": obj(), "tetra.off": off(), "tetra_ascii.ply": ply_ascii(),
        "tetra_le.ply": ply_binary(True), "tetra_be.ply": ply_binary(False),
        "tetra_ascii.stl": stl_ascii(), "tetra_binary.stl": stl_binary(), "tetra.glb": glb(),
        "tetra.gltf": gltf_embedded(), "tetra.dae": dae(), "tetra.3ds": three_ds(),
    }
    for name, data in files.items():
        with open(os.path.join(out, name), "wb") as f:
            f.write(data)
    if len(sys.argv) > 2:
        subprocess.run([sys.argv[2], "segment", os.path.join(out, "tetra.obj"), "--out",
                        os.path.join(out, "tetra.fbx")], check=True, stdout=subprocess.DEVNULL)


if __name__ == "__main__":
    main()
