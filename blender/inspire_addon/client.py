"""The Inspire server's HTTP API as the add-on uses it (the same routes as web/src/api.js and
src/server/server.cpp). Plain Python (urllib), no Blender: the headless test and the operators
share it. Every failure is an ApiError whose message is fit for the panel."""

import glob
import json
import os
import struct
import urllib.error
import urllib.parse
import urllib.request

SERVER_GONE = "Cannot reach the Inspire server at {base}. Is `inspire serve` still running? Start it again and Connect."
WRONG_TOKEN = ("The server refused the token (each launch of `inspire serve` makes a new one). "
               "Paste the URL it printed now (it ends in ?token=...), or use Find local server.")


class ApiError(Exception):
    def __init__(self, message, status=0):
        super().__init__(message)
        self.status = status


def parse_open_url(text):
    """'http://127.0.0.1:PORT/?token=T' (as `inspire serve` prints it) -> (base URL, token).
    A bare address gives an empty token. Raises ApiError for something that is no http URL."""
    text = (text or "").strip()
    if not text:
        raise ApiError("Paste the URL `inspire serve` printed (http://127.0.0.1:PORT/?token=...).")
    if "://" not in text:
        text = "http://" + text
    u = urllib.parse.urlsplit(text)
    if u.scheme != "http" or not u.hostname or u.port is None:
        raise ApiError(f"'{text}' is not the URL `inspire serve` printed (http://127.0.0.1:PORT/?token=...).")
    token = urllib.parse.parse_qs(u.query).get("token", [""])[0]
    host = u.hostname if ":" not in u.hostname else f"[{u.hostname}]"
    return f"http://{host}:{u.port}/", token


def client_file_dir():
    """Where `inspire serve` writes its client file (src/server/client_file.h)."""
    if os.environ.get("XDG_RUNTIME_DIR"):
        return os.path.join(os.environ["XDG_RUNTIME_DIR"], "inspire")
    if os.environ.get("XDG_CONFIG_HOME"):
        return os.path.join(os.environ["XDG_CONFIG_HOME"], "inspire", "run")
    return os.path.join(os.path.expanduser("~"), ".config", "inspire", "run")


def _pid_alive(pid):
    try:
        os.kill(int(pid), 0)
        return True
    except PermissionError:
        return True
    except (OSError, ValueError, TypeError):
        return False


def find_local_servers():
    """The servers running on this machine for this user, newest first, as dicts
    {url, open_url, token, port, pid}. Files of servers whose process is gone are passed over."""
    found = []
    for path in glob.glob(os.path.join(client_file_dir(), "serve-*.json")):
        try:
            with open(path, encoding="utf-8") as f:
                info = json.load(f)
            mtime = os.path.getmtime(path)
        except (OSError, ValueError):
            continue
        if isinstance(info, dict) and info.get("url") and info.get("token") and _pid_alive(info.get("pid")):
            found.append((mtime, info))
    return [info for _, info in sorted(found, key=lambda x: -x[0])]


def decode_mesh(data):
    """'IMS1' binary mesh (src/server/mesh_codec.h) -> (vertices [(x, y, z)], triangles [(a, b, c)])."""
    if len(data) < 12 or data[:4] != b"IMS1":
        raise ApiError("the server sent a mesh in an unknown format")
    nv, nf = struct.unpack_from("<II", data, 4)
    if len(data) < 12 + 12 * nv + 12 * nf:
        raise ApiError("the server sent a truncated mesh")
    flat_v = struct.unpack_from(f"<{3 * nv}f", data, 12)
    flat_f = struct.unpack_from(f"<{3 * nf}I", data, 12 + 12 * nv)
    verts = [flat_v[3 * i:3 * i + 3] for i in range(nv)]
    tris = [flat_f[3 * i:3 * i + 3] for i in range(nf)]
    return verts, tris


class Client:
    """One server (base URL + token). Not thread-safe per instance only in that `timeout` is
    shared; each call is its own request."""

    def __init__(self, base, token, timeout=30):
        self.base = base if base.endswith("/") else base + "/"
        self.token = token
        self.timeout = timeout

    def _open(self, method, path, body=None, content_type=None, timeout=None):
        req = urllib.request.Request(self.base + path.lstrip("/"), data=body, method=method)
        req.add_header("Authorization", f"Bearer {self.token}")
        if content_type:
            req.add_header("Content-Type", content_type)
        try:
            return urllib.request.urlopen(req, timeout=timeout or self.timeout)
        except urllib.error.HTTPError as e:
            msg = f"{e.code} {e.reason}"
            try:
                j = json.loads(e.read().decode("utf-8", "replace"))
                if isinstance(j, dict) and j.get("error"):
                    msg = str(j["error"])
            except ValueError:
                pass
            if e.code == 401:
                msg = WRONG_TOKEN
            raise ApiError(msg, e.code) from None
        except (urllib.error.URLError, ConnectionError, TimeoutError, OSError) as e:
            raise ApiError(SERVER_GONE.format(base=self.base) + f" ({getattr(e, 'reason', e)})", 0) from None

    def request(self, method, path, json_body=None, body=None, content_type=None):
        if json_body is not None:
            body, content_type = json.dumps(json_body).encode(), "application/json"
        with self._open(method, path, body, content_type) as r:
            return r.read()

    def json(self, method, path, json_body=None):
        data = self.request(method, path, json_body=json_body)
        try:
            return json.loads(data.decode("utf-8"))
        except ValueError:
            raise ApiError(f"the server answered {path} with something that is not JSON") from None

    # ---- the routes
    def health(self):
        return self.json("GET", "api/health")

    def libraries(self):
        return self.json("GET", "api/libraries")["libraries"]

    def new_session(self):
        return self.json("POST", "api/sessions")

    def session(self, sid):
        return self.json("GET", f"api/sessions/{sid}")

    def upload_query(self, sid, name, data):
        q = urllib.parse.quote(name)
        return json.loads(self.request("POST", f"api/sessions/{sid}/query?name={q}", body=data,
                                       content_type="application/octet-stream"))

    def add_part(self, sid, library, suggestion):
        return self.json("POST", f"api/sessions/{sid}/parts", {"library": library, "suggestion": suggestion})

    def feedback(self, sid, library, suggestion, kind):
        return self.json("POST", f"api/sessions/{sid}/feedback", {"library": library, "id": suggestion, "kind": kind})

    def discard(self, sid, library, suggestion):
        return self.json("POST", f"api/sessions/{sid}/suggestions/discard", {"library": library, "id": suggestion})

    def part_mesh(self, sid, pid):
        return decode_mesh(self.request("GET", f"api/sessions/{sid}/parts/{pid}/mesh"))

    def export(self, sid, fmt="glb"):
        return self.request("GET", f"api/sessions/{sid}/export?format={fmt}")

    def preview_png(self, library, suggestion, size=160):
        lib = urllib.parse.quote(library, safe="")
        return self.request("GET", f"api/libraries/{lib}/suggestions/{suggestion}/preview.png?size={size}")

    def suggestions(self, sid, libraries=None, models=None, on_event=None, timeout=600):
        """One page of suggestions (the server-sent event stream read to its end). Returns the
        list of suggestion dicts in the page's ranked order (library by library). on_event(name,
        data) is called for every event as it arrives (progress)."""
        params = {}
        if libraries:
            params["libraries"] = ",".join(libraries)
        if models:
            params["models"] = str(models)
        path = f"api/sessions/{sid}/suggestions" + ("?" + urllib.parse.urlencode(params) if params else "")
        by_key, ranked, reasons = {}, [], []
        event, data = None, []
        with self._open("GET", path, timeout=timeout) as r:
            for raw in r:
                line = raw.decode("utf-8", "replace").rstrip("\r\n")
                if line.startswith("event: "):
                    event = line[7:]
                elif line.startswith("data: "):
                    data.append(line[6:])
                elif line == "" and event:
                    payload = json.loads("".join(data)) if data else {}
                    if on_event:
                        on_event(event, payload)
                    if event == "model":
                        for s in payload.get("suggestions", []):
                            by_key[s["key"]] = s
                    elif event == "library-done":
                        ranked += [f"{payload['library']}|{i}" for i in payload.get("ranked", [])]
                        if not payload.get("count") and payload.get("reason"):
                            reasons.append(f"{payload['library']}: {payload['reason']}")
                    elif event == "error":
                        raise ApiError(f"Suggestions failed: {payload.get('error')}", payload.get("status", 500))
                    elif event == "done":
                        break
                    event, data = None, []
        page = [by_key[k] for k in ranked if k in by_key]
        page += [s for k, s in by_key.items() if k not in set(ranked)]
        if not page and reasons:
            raise ApiError("No suggestions: " + "; ".join(reasons))
        return page
