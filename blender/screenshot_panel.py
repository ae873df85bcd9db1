"""Makes docs/images/blender-panel.png, the README's picture of the add-on's panel: Blender's
own window (under Xvfb) with the Inspire sidebar tab open after Connect, Send, Get
suggestions, Add and Pull on a wingless airplane.

    xvfb-run -a -s "-screen 0 1500x950x24" blender --factory-startup --enable-event-simulate \
        --window-geometry 0 0 1500 950 --python blender/screenshot_panel.py -- QUERY.obj OUT.png

with the add-on installed (BLENDER_USER_SCRIPTS=<dir with addons/inspire_addon> and
--addons inspire_addon) and an `inspire serve` running for this user (found through its
client file)."""

import os
import sys

import bpy

args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
QUERY, OUT = args[0], args[1]
steps = []


def view3d():
    for area in bpy.context.screen.areas:
        if area.type == "VIEW_3D":
            return area
    raise RuntimeError("no 3D viewport")


def prepare():
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o)
    bpy.ops.wm.obj_import(filepath=QUERY)  # Y-up OBJ -> Blender's Z-up
    hull = bpy.context.selected_objects[0]
    hull.name = "Hull"
    bpy.context.view_layer.objects.active = hull
    st = bpy.context.window_manager.inspire
    bpy.ops.inspire.find_local()
    bpy.ops.inspire.send()
    bpy.ops.inspire.suggest(wait=True)
    bpy.ops.inspire.add(index=0)
    bpy.ops.inspire.pull()
    hull.select_set(False)
    area = view3d()
    space = area.spaces.active
    space.show_region_ui = True
    space.shading.type = "SOLID"
    print("inspire screenshot:", st.status, st.error, len(st.suggestions), "suggestions")


def close_splash():
    win = bpy.context.window
    win.event_simulate(type="ESC", value="PRESS")
    win.event_simulate(type="ESC", value="RELEASE")


def frame_all():
    area = view3d()
    region = [r for r in area.regions if r.type == "WINDOW"][0]
    with bpy.context.temp_override(window=bpy.context.window, area=area, region=region):
        bpy.ops.view3d.view_all(center=False)


def next_tab():
    # Ctrl + wheel over the sidebar cycles its tabs: Item, Tool, View, then the add-ons' (Inspire).
    area = view3d()
    ui = [r for r in area.regions if r.type == "UI"][0]
    win = bpy.context.window
    x, y = ui.x + ui.width - 10, ui.y + ui.height - 20  # on the tab strip, over no field
    win.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
    win.event_simulate(type="WHEELDOWNMOUSE", value="PRESS", ctrl=True, x=x, y=y)


def shoot():
    bpy.ops.screen.screenshot(filepath=OUT)
    img = bpy.data.images.load(OUT)
    w, h = img.size
    img.scale(w * 3 // 4, h * 3 // 4)  # a modest PNG for the README
    img.filepath_raw = OUT
    img.file_format = "PNG"
    img.save()
    print("inspire screenshot: wrote", OUT, img.size[:])


steps = [close_splash, prepare, frame_all, next_tab, next_tab, next_tab, shoot, lambda: bpy.ops.wm.quit_blender()]


def run():
    if not steps:
        return None
    steps.pop(0)()
    return 0.5


bpy.app.timers.register(run, first_interval=2.0)
