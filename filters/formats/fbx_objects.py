"""The Objects and Connections of an FBX document being built: deterministic ids, links, and
the Model record every mesh, armature and joint shares."""
from __future__ import annotations

from dataclasses import dataclass, field

from lazyrig.formats.fbx_nodes import Node, boolean, i32, i64, object_name, p_node, prop, prop_vec, string

FIRST_OBJECT_ID = 1_000_000  # ids above this never meet the root (0) or small reserved ids


class Ids:
    """Deterministic, unique, positive int64 object ids."""

    def __init__(self) -> None:
        self.next = FIRST_OBJECT_ID

    def __call__(self) -> int:
        self.next += 1
        return self.next


@dataclass
class ObjectGraph:
    """The Objects node, the Connections node and the id source, filled section by section."""

    objects: Node = field(default_factory=lambda: Node(b"Objects"))
    connections: Node = field(default_factory=lambda: Node(b"Connections"))
    new_id: Ids = field(default_factory=Ids)

    def add(self, name: bytes, *props: tuple[bytes, bytes]) -> Node:
        """Append and return an object record."""
        return self.objects.add(name, *props)

    def connect(self, child: int, parent: int, prop_name: str | None = None) -> None:
        """Object-object ('OO') link, or object-property ('OP') when `prop_name` is given."""
        if prop_name is None:
            self.connections.add(b"C", string("OO"), i64(child), i64(parent))
        else:
            self.connections.add(b"C", string("OP"), i64(child), i64(parent), string(prop_name))

    def model(self, model_id: int, name: str, kind: str, translation) -> Node:
        """A Model object of `kind` ('Mesh', 'Null', 'LimbNode') at local `translation`."""
        node = self.add(b"Model", i64(model_id), object_name(name, "Model"), string(kind))
        node.add(b"Version", i32(232))
        p70 = p_node(node)
        prop(p70, "RotationActive", "bool", "", "", i32(1))
        prop(p70, "InheritType", "enum", "", "", i32(1))
        prop(p70, "DefaultAttributeIndex", "int", "Integer", "", i32(0))
        prop_vec(p70, "Lcl Translation", "Lcl Translation", translation)
        prop_vec(p70, "Lcl Rotation", "Lcl Rotation", (0, 0, 0))
        prop_vec(p70, "Lcl Scaling", "Lcl Scaling", (1, 1, 1))
        node.add(b"Shading", boolean(True))
        node.add(b"Culling", string("CullingOff"))
        return node
