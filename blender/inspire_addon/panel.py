"""The sidebar panel (View3D > Sidebar > Inspire): connection, Send, the suggestion list with
pictures and the web UI's four actions, Pull."""

import textwrap

import bpy

from . import ops

# What the card's figures mean (the same words as the web UI's card tooltip and README.md
# "What the numbers mean").
SHARE_TIP = ("share: the part's share of its source model's surface. "
             "model N: the rank of that model among the library models retrieved for your shape")


def _wrapped(layout, text, icon="NONE", width=40):
    lines = textwrap.wrap(text, width) or [""]
    col = layout.column(align=True)
    for k, line in enumerate(lines):
        col.label(text=line, icon=icon if k == 0 else "BLANK1")


class INSPIRE_PT_panel(bpy.types.Panel):
    bl_label = "Inspire"
    bl_idname = "INSPIRE_PT_panel"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Inspire"

    def draw(self, context):
        st = ops.state(context)
        layout = self.layout
        width = max(20, int(context.region.width / 7.5)) if context.region else 40

        box = layout.box()
        if st.connected:
            row = box.row()
            row.label(text=st.base.replace("http://", "").rstrip("/"), icon="LINKED")
            if ops._server["proc"]:
                row.operator("inspire.stop_server", text="", icon="CANCEL")
            box.label(text=f"Libraries: {st.libraries.replace(',', ', ')}")
        else:
            box.label(text="Not connected", icon="UNLINKED")
        box.prop(st, "url", text="URL")
        row = box.row(align=True)
        row.operator("inspire.connect", icon="PLUGIN")
        row.operator("inspire.find_local", icon="VIEWZOOM")
        sub = box.column(align=True)
        sub.prop(st, "library_file")
        sub.prop(st, "executable")
        sub.operator("inspire.start_server", icon="PLAY")

        if st.error:
            err = layout.box()
            err.alert = True
            _wrapped(err, st.error, icon="ERROR", width=width)
        elif st.status:
            _wrapped(layout, st.status, icon="INFO", width=width)

        col = layout.column(align=True)
        col.enabled = st.connected
        row = col.row(align=True)
        row.operator("inspire.send", icon="EXPORT")
        row.operator("inspire.open_browser", text="", icon="URL")
        if st.query_name:
            col.label(text=f"Query: {st.query_name}", icon="MESH_DATA")
        row = col.row(align=True)
        row.enabled = bool(st.session) and not st.busy
        row.operator("inspire.suggest", icon="LIGHT_SUN" if not st.busy else "SORTTIME")
        row.operator("inspire.pull", text=f"Pull ({st.parts})", icon="IMPORT")

        for i, s in enumerate(st.suggestions):
            card = layout.box()
            model, _, segment = s.label.partition(" · ")
            card.label(text=f"[{i + 1}] {model}", icon="CHECKMARK" if s.added else "NONE")
            row = card.row()
            icon = ops.preview_icon(s.key)
            if icon:
                row.template_icon(icon_value=icon, scale=5.0)
            info = row.column(align=True)
            info.label(text=segment)
            info.label(text=f"model {s.model_rank}")
            info.label(text=f"{s.share * 100:.0f}% of surface")
            if s.feedback:
                info.label(text=f"{s.feedback} like this", icon="SORT_ASC" if s.feedback == "more" else "SORT_DESC")
            actions = card.row(align=True)
            actions.operator("inspire.add", text="Add", icon="ADD").index = i
            op = actions.operator("inspire.feedback", text="More")
            op.index, op.kind = i, "more"
            op = actions.operator("inspire.feedback", text="Fewer")
            op.index, op.kind = i, "fewer"
            actions.operator("inspire.discard", text="", icon="X").index = i


def register():
    bpy.utils.register_class(INSPIRE_PT_panel)


def unregister():
    bpy.utils.unregister_class(INSPIRE_PT_panel)
