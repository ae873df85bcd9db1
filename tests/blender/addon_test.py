"""Runs inside Blender (background mode, add-on enabled): see run_addon_test.sh.

Starts `inspire serve` on a small generated library (made once per build tree), then, through
the add-on's operators only: the errors for a wrong token, an object without a mesh and a
server that is gone; Connect (pasted URL) and Find local server (the client file); Send a
wingless airplane (moved and turned, so world transforms matter); a page of suggestions;
More like this, Fewer, Discard; Add two parts; Pull; and checks the pulled objects' vertex
counts and world-space vertices against the server's mock-up export (GLB, Y-up, converted to
Blender's Z-up), that the placement is the object transform (not baked), and that a second
Pull updates instead of duplicating."""

import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import traceback

import bpy
from mathutils import Matrix, Vector

from inspire_addon import client as api
from inspire_addon.glb import read_glb

EXE = os.environ["INSPIRE_EXE"]
WORK = os.environ["INSPIRE_TEST_WORK"]
T0 = time.time()


def log(msg):
    print(f"[addon-test {time.time() - T0:5.1f}s] {msg}", flush=True)


def check(cond, what):
    if not cond:
        raise AssertionError(f"check failed: {what}")
    log(f"ok: {what}")


def library():
    """14 generated models (2 per class), indexed once per build tree."""
    lib = os.path.join(WORK, "addon-test.inspire")
    if not os.path.exists(os.path.join(WORK, ".indexed")):
        log("generating and indexing the test library")
        subprocess.run([EXE, "generate-library", "--out", os.path.join(WORK, "models"), "--per-class", "2"],
                       check=True, stdout=subprocess.DEVNULL)
        subprocess.run([EXE, "index", os.path.join(WORK, "models"), "--library", lib, "--samples", "1500"],
                       check=True, stdout=subprocess.DEVNULL)
        open(os.path.join(WORK, ".indexed"), "w").write("ok\n")
    return lib


def start_server(lib, runtime_dir):
    web = os.path.join(WORK, "web")
    os.makedirs(web, exist_ok=True)
    with open(os.path.join(web, "index.html"), "w") as f:
        f.write("<!doctype html><title>Inspire</title>")
    env = dict(os.environ, XDG_RUNTIME_DIR=runtime_dir)
    proc = subprocess.Popen([EXE, "serve", "--library", lib, "--port", "0", "--web", web, "--warm-up-mb", "0", "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    found = []
    ready = threading.Event()

    def read():
        for line in proc.stdout:
            m = re.search(r"open (http://\S+)", line)
            if m and not found:
                found.append(m.group(1))
                ready.set()
        ready.set()
    threading.Thread(target=read, daemon=True).start()
    ready.wait(60)
    if not found:
        proc.kill()
        raise AssertionError("inspire serve did not start")
    return proc, found[0]


def read_off(path):
    tok = open(path).read().split()
    nv, nf = int(tok[1]), int(tok[2])
    i = 4
    V = [tuple(float(t) for t in tok[i + 3 * k:i + 3 * k + 3]) for k in range(nv)]
    i += 3 * nv
    F = []
    for _ in range(nf):
        n = int(tok[i])
        F.append(tuple(int(t) for t in tok[i + 1:i + 1 + n]))
        i += 1 + n
    return V, F


def face_labels(path, nf):
    lines = [l.strip() for l in open(path) if l.strip()]
    out = [""] * nf
    for k in range(0, len(lines) - 1, 2):
        for s in lines[k + 1].split():
            out[int(s) - 1] = lines[k]
    return out


def op(name, **kw):
    """Runs bpy.ops.inspire.<name>; returns (result set, the panel's error)."""
    try:
        r = getattr(bpy.ops.inspire, name)(**kw)
    except RuntimeError:  # an operator that reported an error
        r = {"CANCELLED"}
    return r, bpy.context.window_manager.inspire.error


def main():
    st = bpy.context.window_manager.inspire
    runtime = tempfile.mkdtemp(prefix="inspire-addon-test-run-")
    os.environ["XDG_RUNTIME_DIR"] = runtime  # where the add-on looks for the client file
    lib = library()
    proc, url = start_server(lib, runtime)
    log(f"server at {url}")
    try:
        run(st, url, runtime, proc, lib)
    finally:
        if proc.poll() is None:
            proc.kill()
        shutil.rmtree(runtime, ignore_errors=True)


def run(st, url, runtime, proc, lib):
    scene = bpy.context.scene
    for o in list(scene.objects):
        bpy.data.objects.remove(o)

    # ---- errors the panel shows
    bad = re.sub(r"token=\w+", "token=" + "0" * 32, url)
    r, err = op("connect", url=bad)
    check(r == {"CANCELLED"} and "refused the token" in err and not st.connected, f"a wrong token is a clear error: {err}")
    r, err = op("connect", url="http://127.0.0.1:1/?token=" + "0" * 32)
    check(r == {"CANCELLED"} and "Cannot reach the Inspire server" in err, f"no server there is a clear error: {err}")

    # ---- connect: pasted URL, then the client file
    r, err = op("connect", url=url)
    check(r == {"FINISHED"} and st.connected and st.libraries == "addon-test", f"connected by the pasted URL ({err})")
    st.connected = False
    r, err = op("find_local")
    check(r == {"FINISHED"} and st.connected and st.base == api.parse_open_url(url)[0],
          f"connected through the client file in {runtime} ({err})")

    # ---- an object without a mesh
    empty = bpy.data.objects.new("JustAnEmpty", None)
    scene.collection.objects.link(empty)
    bpy.ops.object.select_all(action="DESELECT")
    empty.select_set(True)
    r, err = op("send")
    check(r == {"CANCELLED"} and "'JustAnEmpty' has no mesh" in err, f"an object without a mesh is a clear error: {err}")
    flat = bpy.data.objects.new("NoFaces", bpy.data.meshes.new("no-faces"))
    flat.data.from_pydata([(0, 0, 0), (1, 0, 0)], [(0, 1)], [])
    scene.collection.objects.link(flat)
    empty.select_set(False)
    flat.select_set(True)
    r, err = op("send")
    check(r == {"CANCELLED"} and "'NoFaces' has no mesh faces" in err, f"a mesh without faces is a clear error: {err}")
    flat.select_set(False)

    # ---- the query: a library airplane without its wings, moved and turned in the scene
    air = os.path.join(os.environ["INSPIRE_TEST_WORK"], "models", "Airplane")
    off = sorted(f for f in os.listdir(air) if f.endswith(".off"))[0]
    V, F = read_off(os.path.join(air, off))
    labels = face_labels(os.path.join(air, off.replace(".off", "_labels.txt")), len(F))
    keep = [f for f, l in zip(F, labels) if l != "wing"]
    used = sorted({i for f in keep for i in f})
    remap = {old: new for new, old in enumerate(used)}
    # The generated models are Y-up (as OFF files usually are): stand it on Blender's Z.
    me = bpy.data.meshes.new("hull")
    me.from_pydata([(V[i][0], -V[i][2], V[i][1]) for i in used], [], [tuple(remap[i] for i in f) for f in keep])
    me.update()
    hull = bpy.data.objects.new("Hull", me)
    scene.collection.objects.link(hull)
    hull.matrix_world = Matrix.Translation((3.0, -2.0, 1.5)) @ Matrix.Rotation(math.radians(30), 4, "Z") @ Matrix.Scale(2.0, 4)
    bpy.ops.object.select_all(action="DESELECT")
    hull.select_set(True)
    bpy.context.view_layer.objects.active = hull
    r, err = op("send")
    check(r == {"FINISHED"} and st.session, f"sent the hull ({st.status}{err})")
    c = api.Client(st.base, st.token)
    q = c.session(st.session)["query"]
    from inspire_addon.ops import open_url_for_session
    check(open_url_for_session(st) == f"{st.base}?token={st.token}#session={st.session}",
          "Open in browser names this session for the web UI (#session=)")
    check(q and q["faces"] == len(keep), f"the server's query has the hull's {len(keep)} faces")

    # ---- suggestions, feedback, discard
    r, err = op("suggest")
    check(r == {"FINISHED"} and len(st.suggestions) >= 3, f"a page of {len(st.suggestions)} suggestions ({err})")
    first_key = st.suggestions[0].key
    r, err = op("feedback", index=0, kind="more")
    fb = c.session(st.session)["feedback"]["addon-test"]
    check(r == {"FINISHED"} and fb["more"] and len(st.suggestions) > 0, f"More like this is recorded ({err})")
    liked = [s.key for s in st.suggestions if s.feedback == "more"]
    check(liked == [first_key] or (first_key not in [s.key for s in st.suggestions] and not liked),
          f"the new page marks the liked card ({liked})")
    r, err = op("feedback", index=1, kind="fewer")
    fb = c.session(st.session)["feedback"]["addon-test"]
    check(r == {"FINISHED"} and fb["fewer"], f"Fewer is recorded ({err})")
    keys_before = [s.key for s in st.suggestions]
    r, err = op("discard", index=len(st.suggestions) - 1)
    check(r == {"FINISHED"} and keys_before[-1] not in [s.key for s in st.suggestions], f"Discard replaces or drops the card ({st.status}{err})")
    log(f"first card before feedback: {first_key}")

    # ---- add two parts, pull
    r, err = op("add", index=0)
    check(r == {"FINISHED"} and st.parts == 1, f"added a part ({st.status}{err})")
    r, err = op("pull")
    check(r == {"FINISHED"}, f"pulled ({st.status}{err})")
    coll = bpy.data.collections["Inspire"]
    check(len(coll.objects) == 1, "one object in the Inspire collection")
    first = coll.objects[0]
    first_name = first.name
    r, err = op("add", index=1)
    check(r == {"FINISHED"} and st.parts == 2, f"added a second part ({st.status}{err})")
    r, err = op("pull")
    check(r == {"FINISHED"} and len(coll.objects) == 2 and first_name in coll.objects,
          f"a second pull adds the new part and keeps the first object ({st.status})")
    r, err = op("pull")
    check(r == {"FINISHED"} and len(coll.objects) == 2 and "0 new" in st.status, f"pulling again duplicates nothing ({st.status})")

    # ---- against the server's mock-up export
    exported = read_glb(c.export(st.session, "glb"))
    parts = c.session(st.session)["parts"]
    to_blender = lambda p: Vector((p[0], -p[2], p[1]))  # glTF Y-up -> Blender Z-up
    for p in parts:
        obj = next(o for o in coll.objects if o["inspire_part"] == p["id"])
        node = next(n for n in exported if n.startswith(f"part{p['id']}_"))
        ref = exported[node]
        check(re.fullmatch(r".+ seg \d+(\.\d+)?", obj.name) is not None, f"object named after model and segment: '{obj.name}' ({p['label']})")
        check(len(obj.data.vertices) == len(ref), f"part {p['id']}: {len(obj.data.vertices)} vertices, as in the export")
        world = [obj.matrix_world @ v.co for v in obj.data.vertices]
        err_max = max((w - to_blender(e)).length for w, e in zip(world, ref))
        size = max((to_blender(a) - to_blender(ref[0])).length for a in ref)
        check(err_max < 1e-4 * max(1.0, size) + 1e-5, f"part {p['id']}: world vertices match the export (max error {err_max:.2e})")
        t = obj.matrix_world.translation
        check(t.length > 1e-3, f"part {p['id']}: its placement is the object transform (translation {tuple(round(x, 3) for x in t)})")
        local_centre = sum((v.co for v in obj.data.vertices), Vector()) / len(obj.data.vertices)
        check(local_centre.length < 1e-3 * max(1.0, size), f"part {p['id']}: the mesh is in the part's own frame, not baked")
    # The query's export equals the hull as the scene has it (units and up axis round-trip).
    qref = exported["query"]
    hull_world = [hull.matrix_world @ v.co for v in hull.data.vertices]
    for pick, what in ((min, "lowest"), (max, "highest")):
        a = [pick(to_blender(p)[k] for p in qref) for k in range(3)]
        b = [pick(p[k] for p in hull_world) for k in range(3)]
        check(max(abs(x - y) for x, y in zip(a, b)) < 1e-3, f"the exported query's {what} corner is the hull's in the scene: same units and axes")

    # ---- the server gone: a clear error
    proc.terminate()
    proc.wait(10)
    check(not os.listdir(os.path.join(runtime, "inspire")), "the server removed its client file when it stopped")
    r, err = op("pull")
    check(r == {"CANCELLED"} and "Cannot reach the Inspire server" in err, f"pull with the server gone: {err}")
    r, err = op("suggest")
    check(r == {"CANCELLED"} and "Cannot reach the Inspire server" in err, f"suggestions with the server gone: {err}")

    # ---- a server started from the panel on a library file
    st.library_file = lib
    r, err = op("start_server", extra_args=f"--web {os.path.join(WORK, 'web')} --warm-up-mb 0 --quiet")
    check(r == {"FINISHED"} and st.connected and st.libraries == "addon-test", f"started a server from the panel ({st.status}{err})")
    r, err = op("stop_server")
    check(r == {"FINISHED"} and not st.connected, "stopped it")


try:
    main()
    log("PASS")
except Exception:
    traceback.print_exc()
    log("FAIL")
    sys.exit(1)
