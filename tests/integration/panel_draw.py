"""Drawing a panel in background mode, recording what it draws (a helper module the tests
share): every ``prop()`` must name a real property, every operator property set must exist."""

import bpy


class RecordingLayout:
    """Stands in for ``UILayout``: records what a panel draws and checks each property name."""

    def __init__(self, log, owners=None):
        self.log = log
        self.owners = owners if owners is not None else []  # the ID whose property each prop() drew
        self.use_property_split = False
        self.use_property_decorate = True
        self.enabled = True
        self.active = True

    def _child(self, *args, **kwargs):
        return RecordingLayout(self.log, self.owners)

    row = column = box = split = column_flow = grid_flow = _child

    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no property {name!r}"
        self.log.append(("prop", name))
        self.owners.append(getattr(data, "id_data", data))

    def operator(self, idname, **kwargs):
        category, name = idname.split(".")
        operator_type = getattr(getattr(bpy.ops, category), name)
        properties = operator_type.get_rna_type().properties
        self.log.append(("operator", idname))
        recorded = OperatorProperties(properties)
        self.log.append(("settings", (idname, recorded.values)))
        return recorded

    def label(self, text="", **kwargs):
        self.log.append(("label", text))

    def separator(self, **kwargs):
        pass

    def template_icon(self, icon_value=0, scale=1.0):
        self.log.append(("icon", icon_value))


class OperatorProperties:
    """Stands in for an operator's properties in a layout: checks and records what is set."""

    def __init__(self, properties):
        object.__setattr__(self, "_properties", properties)
        object.__setattr__(self, "values", {})

    def __setattr__(self, name, value):
        assert name in self._properties, f"operator has no property {name!r}"
        self.values[name] = value


class Context:
    def __init__(self, **members):
        self.__dict__.update(members)


def draw(panel_id, context, owners=None):
    """What the panel draws; ``owners`` (a list) receives the ID of each property it drew."""
    panel = getattr(bpy.types, panel_id)
    assert panel.poll(context) if hasattr(panel, "poll") else True
    log = []
    fake_self = Context(layout=RecordingLayout(log, owners))
    panel.draw(fake_self, context)
    return log
