"""The add-on's state (WindowManager.inspire: not saved in the .blend, so neither is the
token) and its operators. Network calls go through client.py; errors land in the panel
(state.error) and in Blender's report line."""

import os
import queue
import re
import shutil
import subprocess
import tempfile
import threading
import webbrowser

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, IntProperty, PointerProperty,
                       StringProperty)
from mathutils import Matrix

from . import client as api
from .glb import write_glb

COLLECTION = "Inspire"

# Blender is Z-up, glTF (what the server is sent and exports) Y-up: (x, y, z)_blender = C (x, y, z)_gltf.
C = Matrix(((1, 0, 0, 0), (0, 0, -1, 0), (0, 1, 0, 0), (0, 0, 0, 1)))
C_INV = C.inverted()

_server = {"proc": None, "log": ""}     # a server this add-on started
_previews = {"coll": None, "dir": None}  # bpy.utils.previews collection and the folder of the PNGs
_jobs = queue.Queue()                    # results of background suggestion pages, for the timer


class InspireSuggestion(bpy.types.PropertyGroup):
    library: StringProperty()
    suggestion: StringProperty()   # "<model id>.<segment>"
    key: StringProperty()
    label: StringProperty()        # class · model file, segment
    share: bpy.props.FloatProperty()
    score: bpy.props.FloatProperty()
    model_rank: IntProperty()
    feedback: StringProperty()     # "more", "fewer" or ""
    added: BoolProperty()


class InspireState(bpy.types.PropertyGroup):
    url: StringProperty(name="Server URL",
                        description="The URL `inspire serve` printed: http://127.0.0.1:PORT/?token=...")
    base: StringProperty()         # http://host:port/ once connected
    token: StringProperty(subtype="PASSWORD")
    connected: BoolProperty()
    libraries: StringProperty()    # comma-separated, as the server names them
    session: StringProperty()
    query_name: StringProperty()
    error: StringProperty()
    status: StringProperty()
    busy: BoolProperty()
    library_file: StringProperty(name="Library", subtype="FILE_PATH",
                                 description="A library file (.inspire) to start a server on")
    executable: StringProperty(name="inspire", subtype="FILE_PATH",
                               description="The inspire executable (empty: INSPIRE_EXE or `inspire` on PATH)")
    suggestions: CollectionProperty(type=InspireSuggestion)
    parts: IntProperty()


def state(context=None):
    return (context or bpy.context).window_manager.inspire


def _client(st):
    if not st.connected or not st.base:
        raise api.ApiError("Not connected: paste the URL `inspire serve` printed and press Connect.")
    return api.Client(st.base, st.token)


def _redraw():
    wm = bpy.context.window_manager
    for win in getattr(wm, "windows", []):
        for area in win.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


class _Op:
    """Shared by the operators: run(context) does the work; ApiError becomes the panel's error."""
    bl_options = {"REGISTER"}

    def execute(self, context):
        st = state(context)
        try:
            st.error = ""
            msg = self.run(context, st)
            if msg:
                st.status = msg
                self.report({"INFO"}, msg)
            return {"FINISHED"}
        except api.ApiError as e:
            st.error = str(e)
            if e.status == 404 and "unknown session" in str(e):
                st.session = ""
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        finally:
            _redraw()


def _connect(st, base, token):
    c = api.Client(base, token, timeout=10)
    c.health()                      # the server is there
    libs = c.libraries()            # the token is right (401 otherwise)
    st.base, st.token, st.connected = base, token, True
    st.libraries = ",".join(l["name"] for l in libs)
    st.session = ""
    st.suggestions.clear()
    names = ", ".join(f"{l['name']}: {l['models']} models" for l in libs)
    return f"Connected to {base} ({names})"


class INSPIRE_OT_connect(_Op, bpy.types.Operator):
    """Connect to the server whose URL (with ?token=) is pasted above"""
    bl_idname = "inspire.connect"
    bl_label = "Connect"
    url: StringProperty(name="URL", description="Overrides the panel's URL field")

    def run(self, context, st):
        if self.url:
            st.url = self.url
        base, token = api.parse_open_url(st.url)
        if not token:
            raise api.ApiError("The URL has no ?token=...: paste the whole URL `inspire serve` printed.")
        return _connect(st, base, token)


class INSPIRE_OT_find_local(_Op, bpy.types.Operator):
    """Connect to the newest `inspire serve` running on this machine for this user (from the
    file it leaves for local tools)"""
    bl_idname = "inspire.find_local"
    bl_label = "Find local server"

    def run(self, context, st):
        servers = api.find_local_servers()
        if not servers:
            raise api.ApiError(f"No running `inspire serve` left its file in {api.client_file_dir()}. "
                               "Start one (or Start server below), or paste its URL.")
        last = None
        for info in servers:
            try:
                base, token = api.parse_open_url(info.get("open_url") or info["url"])
                msg = _connect(st, base, token or info["token"])
                st.url = info.get("open_url", "")
                return msg
            except api.ApiError as e:
                last = e
        raise last


def _executable(st):
    exe = bpy.path.abspath(st.executable) if st.executable else (os.environ.get("INSPIRE_EXE") or shutil.which("inspire"))
    if not exe or not os.path.isfile(exe):
        raise api.ApiError("Cannot find the inspire executable: set its path (build/inspire) in the panel.")
    return exe


class INSPIRE_OT_start_server(_Op, bpy.types.Operator):
    """Start `inspire serve` on the chosen library file and connect to it"""
    bl_idname = "inspire.start_server"
    bl_label = "Start server"
    extra_args: StringProperty(description="More arguments for inspire serve, space-separated (e.g. --web DIR)")
    wait_s: IntProperty(default=60, min=1)

    def run(self, context, st):
        lib = bpy.path.abspath(st.library_file)
        if not lib or not os.path.isfile(lib):
            raise api.ApiError("Choose a library file (.inspire) to start a server on.")
        _stop_server()
        args = [_executable(st), "serve", "--library", lib, "--port", "0"] + self.extra_args.split()
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        _server["proc"], _server["log"] = proc, ""
        found = queue.Queue()

        def read():
            for line in proc.stdout:
                _server["log"] += line
                m = re.search(r"open (http://\S+)", line)
                if m:
                    found.put(m.group(1))
            found.put(None)
        threading.Thread(target=read, daemon=True).start()
        try:
            url = found.get(timeout=self.wait_s)
        except queue.Empty:
            url = None
        if not url:
            _stop_server()
            raise api.ApiError("inspire serve did not start: " + (_server["log"].strip()[-400:] or "no output"))
        st.url = url
        base, token = api.parse_open_url(url)
        return _connect(st, base, token)


def _stop_server():
    p = _server["proc"]
    if p and p.poll() is None:
        p.terminate()
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
    _server["proc"] = None


class INSPIRE_OT_stop_server(_Op, bpy.types.Operator):
    """Stop the server this panel started"""
    bl_idname = "inspire.stop_server"
    bl_label = "Stop server"

    def run(self, context, st):
        _stop_server()
        st.connected = False
        return "Server stopped"


def _selection_parts(context):
    """The selected objects as GLB parts in world coordinates, converted to glTF's Y-up."""
    objs = [o for o in context.selected_objects]
    if not objs:
        raise api.ApiError("Select the objects to send (your rough shape) first.")
    depsgraph = context.evaluated_depsgraph_get()
    parts = []
    for o in objs:
        if o.type not in {"MESH", "CURVE", "SURFACE", "META", "FONT"}:
            raise api.ApiError(f"'{o.name}' has no mesh (a {o.type.lower()} object): select mesh objects only.")
        ev = o.evaluated_get(depsgraph)
        me = ev.to_mesh()
        try:
            if me is None or not me.polygons:
                raise api.ApiError(f"'{o.name}' has no mesh faces to send.")
            me.calc_loop_triangles()
            to_gltf = C_INV @ o.matrix_world
            verts = [tuple(to_gltf @ v.co) for v in me.vertices]
            tris = [tuple(t.vertices) for t in me.loop_triangles]
        finally:
            ev.to_mesh_clear()
        parts.append((o.name, verts, tris))
    return parts


def _ensure_session(st, c):
    if st.session:
        try:
            c.session(st.session)
            return st.session
        except api.ApiError as e:
            if e.status != 404:
                raise
    st.session = c.new_session()["session"]
    return st.session


class INSPIRE_OT_send(_Op, bpy.types.Operator):
    """Send the selected objects as the session's query (a new query starts a new mock-up)"""
    bl_idname = "inspire.send"
    bl_label = "Send selection"

    def run(self, context, st):
        c = _client(st)
        parts = _selection_parts(context)
        sid = _ensure_session(st, c)
        name = (parts[0][0] if len(parts) == 1 else "blender-selection")
        name = re.sub(r"[^A-Za-z0-9._-]+", "_", name)[:60] + ".glb"
        out = c.upload_query(sid, name, write_glb(parts))
        st.query_name = name
        st.suggestions.clear()
        st.parts = len(out.get("parts", []))
        q = out.get("query") or {}
        return f"Sent {len(parts)} object(s) as {name}: {q.get('faces', '?')} faces. Get suggestions next."


def open_url_for_session(st):
    """The web UI on this session: the token traded for the browser's cookie, the session in
    the fragment (web/src/main.js opens it instead of a new one)."""
    return f"{st.base}?token={st.token}#session={st.session}"


class INSPIRE_OT_open_browser(_Op, bpy.types.Operator):
    """Open this session in the web UI"""
    bl_idname = "inspire.open_browser"
    bl_label = "Open in browser"

    def run(self, context, st):
        if not st.session:
            raise api.ApiError("Send a query first.")
        webbrowser.open(open_url_for_session(st))
        return "Opened the session in the browser"


# ---------------------------------------------------------------- suggestions

def _preview_collection():
    if _previews["coll"] is None:
        from bpy.utils import previews
        _previews["coll"] = previews.new()
        _previews["dir"] = tempfile.mkdtemp(prefix="inspire-previews-")
    return _previews["coll"]


def preview_icon(key):
    coll = _previews["coll"]
    return coll[key].icon_id if coll is not None and key in coll else 0


def _fetch_page(base, token, sid, libraries, with_previews):
    """Runs off the main thread: the page, then each card's picture saved to a file."""
    c = api.Client(base, token)
    page = c.suggestions(sid, libraries or None)
    pictures = {}
    if with_previews:
        folder = _previews["dir"]
        for s in page:
            try:
                path = os.path.join(folder, re.sub(r"[^A-Za-z0-9._-]", "_", s["key"]) + ".png")
                with open(path, "wb") as f:
                    f.write(c.preview_png(s["library"], s["id"]))
                pictures[s["key"]] = path
            except (api.ApiError, OSError):
                pass  # a card without its picture still works
    return page, pictures, c.session(sid)  # the session: which cards are added or have feedback


def _apply_page(st, page, pictures, session_state=None):
    st.suggestions.clear()
    coll = _previews["coll"]
    for s in page:
        it = st.suggestions.add()
        it.library, it.suggestion, it.key = s["library"], s["id"], s["key"]
        it.label = f"{s.get('class', '')} {s.get('model_name', '')} · segment {s.get('segment', '')}"
        it.share, it.score, it.model_rank = s.get("share", 0.0), s.get("score", 0.0), s.get("model_rank", 0)
        if coll is not None and s["key"] in pictures:
            if s["key"] in coll:
                del coll[s["key"]]
            coll.load(s["key"], pictures[s["key"]], "IMAGE")
    _mark_cards(st, session_state)
    return f"{len(page)} suggestions"


def _mark_cards(st, session_state=None):
    if session_state is None:
        return
    fb = session_state.get("feedback", {})
    added = {(p["library"], p["suggestion"]) for p in session_state.get("parts", [])}
    for it in st.suggestions:
        f = fb.get(it.library, {})
        it.feedback = "more" if it.suggestion in f.get("more", []) else "fewer" if it.suggestion in f.get("fewer", []) else ""
        it.added = (it.library, it.suggestion) in added
    st.parts = len(session_state.get("parts", []))


def _poll_jobs():
    try:
        kind, payload = _jobs.get_nowait()
    except queue.Empty:
        return 0.2
    st = state()
    st.busy = False
    if kind == "error":
        st.error = payload
    else:
        st.error = ""
        st.status = _apply_page(st, *payload)
    _redraw()
    return None


def get_page(st, wait):
    c = _client(st)
    if not st.session:
        raise api.ApiError("Send a query first (select your shape and press Send selection).")
    with_previews = not bpy.app.background
    if with_previews:
        _preview_collection()
    libs = [l for l in st.libraries.split(",") if l]
    if wait:
        return _apply_page(st, *_fetch_page(c.base, c.token, st.session, libs, with_previews))
    st.busy = True
    st.status = "Getting suggestions…"

    def work(base=c.base, token=c.token, sid=st.session):
        try:
            _jobs.put(("page", _fetch_page(base, token, sid, libs, with_previews)))
        except api.ApiError as e:
            _jobs.put(("error", str(e)))
    threading.Thread(target=work, daemon=True).start()
    bpy.app.timers.register(_poll_jobs, first_interval=0.2)
    return "Getting suggestions…"


class INSPIRE_OT_suggest(_Op, bpy.types.Operator):
    """Get a page of suggestions for the session's query and mock-up"""
    bl_idname = "inspire.suggest"
    bl_label = "Get suggestions"
    wait: BoolProperty(default=False, description="Block until the page is in (always so in background mode)")

    def run(self, context, st):
        return get_page(st, self.wait or bpy.app.background)


def _suggestion(st, index):
    if index < 0 or index >= len(st.suggestions):
        raise api.ApiError("That suggestion is no longer listed: get suggestions again.")
    return st.suggestions[index]


class INSPIRE_OT_add(_Op, bpy.types.Operator):
    """Add this part to the mock-up (placed automatically); Pull brings it into the scene"""
    bl_idname = "inspire.add"
    bl_label = "Add"
    index: IntProperty()

    def run(self, context, st):
        s = _suggestion(st, self.index)
        out = _client(st).add_part(st.session, s.library, s.suggestion)
        _mark_cards(st, out)
        return f"Added part {out['part']['id']} ({out['part']['placement']}); Pull to bring it in"


class INSPIRE_OT_feedback(_Op, bpy.types.Operator):
    """More like this / fewer like this: the next page leans toward (or away from) this part"""
    bl_idname = "inspire.feedback"
    bl_label = "Feedback"
    index: IntProperty()
    kind: EnumProperty(items=[("more", "More like this", ""), ("fewer", "Fewer", ""), ("clear", "Clear", "")])
    wait: BoolProperty(default=False)

    def run(self, context, st):
        s = _suggestion(st, self.index)
        out = _client(st).feedback(st.session, s.library, s.suggestion, self.kind)
        _mark_cards(st, out)
        return get_page(st, self.wait or bpy.app.background)  # as the web UI: a new page at once


class INSPIRE_OT_discard(_Op, bpy.types.Operator):
    """Discard: replace with a suggestion from the next lower-ranked model"""
    bl_idname = "inspire.discard"
    bl_label = "Discard"
    index: IntProperty()

    def run(self, context, st):
        s = _suggestion(st, self.index)
        c = _client(st)
        out = c.discard(st.session, s.library, s.suggestion)
        r = out.get("replacement")
        if not r or any(it.key == r["key"] for it in st.suggestions):
            st.suggestions.remove(self.index)
            return "Discarded; no further suggestion from lower-ranked models"
        s.library, s.suggestion, s.key = r["library"], r["id"], r["key"]
        s.label = f"{r.get('class', '')} {r.get('model_name', '')} · segment {r.get('segment', '')}"
        s.share, s.score, s.model_rank, s.feedback, s.added = r.get("share", 0.0), r.get("score", 0.0), r.get("model_rank", 0), "", False
        if not bpy.app.background:
            try:
                coll = _preview_collection()
                path = os.path.join(_previews["dir"], re.sub(r"[^A-Za-z0-9._-]", "_", r["key"]) + ".png")
                with open(path, "wb") as f:
                    f.write(c.preview_png(r["library"], r["id"]))
                if r["key"] not in coll:
                    coll.load(r["key"], path, "IMAGE")
            except (api.ApiError, OSError):
                pass
        return f"Discarded; replaced by {r['key']}"


# ---------------------------------------------------------------- pull

def part_object_name(part):
    """'<source model> seg <n>' from the part's label ("<class> <model file>, segment <n>")."""
    m = re.match(r"^(.*?) ?([^ ]+), segment (\d+)$", part.get("label", ""))
    if not m:
        return f"Inspire part {part['id']}"
    stem = os.path.splitext(m.group(2))[0]
    cls = m.group(1)
    return (f"{cls} {stem} seg {m.group(3)}" if cls else f"{stem} seg {m.group(3)}")[:60]


def _matrix_of(part):
    t = part["transform"]  # 16 numbers, column-major, glTF (Y-up) frame
    return Matrix([[t[c * 4 + r] for c in range(4)] for r in range(4)])


def pull(context, st):
    c = _client(st)
    if not st.session:
        raise api.ApiError("Nothing to pull: send a query and add parts first.")
    session_state = c.session(st.session)
    parts = session_state.get("parts", [])
    coll = bpy.data.collections.get(COLLECTION)
    if coll is None:
        coll = bpy.data.collections.new(COLLECTION)
    if coll.name not in context.scene.collection.children:
        context.scene.collection.children.link(coll)
    mine = {o.get("inspire_part"): o for o in coll.objects if o.get("inspire_session") == st.session}
    made = updated = 0
    for p in parts:
        obj = mine.pop(p["id"], None)
        if obj is None or obj.get("inspire_version") != p["version"] or obj.type != "MESH":
            verts, tris = c.part_mesh(st.session, p["id"])  # the part's own frame (glue, mirror applied)
            me = bpy.data.meshes.new(part_object_name(p))
            me.from_pydata([(v[0], -v[2], v[1]) for v in verts], [], [tuple(t) for t in tris])  # C @ v
            me.validate(clean_customdata=False)
            me.update()
            if obj is None:
                obj = bpy.data.objects.new(part_object_name(p), me)
                coll.objects.link(obj)
                obj["inspire_session"], obj["inspire_part"] = st.session, p["id"]
                made += 1
            else:
                old = obj.data
                obj.data = me
                if old.users == 0:
                    bpy.data.meshes.remove(old)
                updated += 1
            obj["inspire_version"] = p["version"]
            obj["inspire_library"], obj["inspire_suggestion"] = p["library"], p["suggestion"]
        else:
            updated += 1
        # The placement as the object's transform (not baked), in Blender's Z-up frame.
        obj.matrix_world = C @ _matrix_of(p) @ C_INV
    removed = 0
    for obj in mine.values():  # parts taken out of the mock-up since the last pull
        me = obj.data
        bpy.data.objects.remove(obj)
        if me and me.users == 0:
            bpy.data.meshes.remove(me)
        removed += 1
    st.parts = len(parts)
    _mark_cards(st, session_state)
    return f"Pulled {len(parts)} part(s): {made} new, {updated} updated, {removed} removed"


class INSPIRE_OT_pull(_Op, bpy.types.Operator):
    """Bring the session's mock-up parts into the "Inspire" collection (updates them on a second pull)"""
    bl_idname = "inspire.pull"
    bl_label = "Pull mock-up parts"

    def run(self, context, st):
        return pull(context, st)


classes = (InspireSuggestion, InspireState, INSPIRE_OT_connect, INSPIRE_OT_find_local, INSPIRE_OT_start_server,
           INSPIRE_OT_stop_server, INSPIRE_OT_send, INSPIRE_OT_open_browser, INSPIRE_OT_suggest, INSPIRE_OT_add,
           INSPIRE_OT_feedback, INSPIRE_OT_discard, INSPIRE_OT_pull)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.WindowManager.inspire = PointerProperty(type=InspireState)


def unregister():
    _stop_server()
    if _previews["coll"] is not None:
        from bpy.utils import previews
        previews.remove(_previews["coll"])
        _previews["coll"] = None
    if _previews["dir"]:
        shutil.rmtree(_previews["dir"], ignore_errors=True)
        _previews["dir"] = None
    del bpy.types.WindowManager.inspire
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
