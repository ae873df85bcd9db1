"""Inspire for Blender: part suggestions from a running `inspire serve`, in the 3D viewport's
sidebar (N panel, tab "Inspire").

Connect (the URL `inspire serve` printed, the client file a local server leaves, or a server
started here on a library file), Send the selected objects as the session's query, get the
suggestions with their pictures, Add / More like this / Fewer / Discard as in the web UI, and
Pull the session's mock-up parts into the "Inspire" collection: one object per part, named
after its source model and segment, its placement as the object transform, in the scene's
units and Z-up axis. Pulling again updates those objects instead of adding new ones.

Talks to the server only through its HTTP API (client.py); see README.md "Blender"."""

bl_info = {
    "name": "Inspire part suggestions",
    "author": "Inspire",
    "version": (1, 0, 0),
    "blender": (3, 4, 0),
    "location": "View3D > Sidebar > Inspire",
    "description": "Data-driven part suggestions from a running `inspire serve` (Chaudhuri & Koltun 2010)",
    "category": "3D View",
}

if "bpy" in locals():
    import importlib
    from . import client, glb, ops, panel  # noqa: F811
    for m in (client, glb, ops, panel):
        importlib.reload(m)
else:
    from . import client, glb, ops, panel  # noqa: F401

import bpy


def register():
    ops.register()
    panel.register()


def unregister():
    panel.unregister()
    ops.unregister()
