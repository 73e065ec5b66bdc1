"""The FBX document's frame around the objects: FBXHeaderExtension, FileId/CreationTime/Creator,
GlobalSettings (axes, unit scale and frame rate of the input), Documents/References,
Definitions and Takes."""
from __future__ import annotations

from lazyrig.formats.fbx_convert import axis_system, time_mode
from lazyrig.formats.fbx_nodes import FBX_VERSION, Node, f64, i32, i64, object_name, p_node, prop, prop_vec, raw, string
from lazyrig.model.rigged import RiggedMesh

# FBX readers pair a fixed CreationTime with a fixed FileId (and footer id); files written at a
# fixed time are also byte-reproducible, which keeps outputs deterministic.
CREATION_TIME = b"1970-01-01 10:00:00:000"
FILE_ID = bytes.fromhex("28b32aebb624ccc2bfc8b02aa92bfcf1")
CREATOR = "lazyrig FBX writer"
CREATION_STAMP = (("Version", 1000), ("Year", 1970), ("Month", 1), ("Day", 1), ("Hour", 10),
                  ("Minute", 0), ("Second", 0), ("Millisecond", 0))  # the same fixed time, as fields
CM_PER_M = 100.0  # FBX's UnitScaleFactor counts centimetres per unit


def header_nodes() -> list[Node]:
    """FBXHeaderExtension (with its SceneInfo), FileId, CreationTime and Creator."""
    ext = Node(b"FBXHeaderExtension")
    ext.add(b"FBXHeaderVersion", i32(1003))
    ext.add(b"FBXVersion", i32(FBX_VERSION))
    ext.add(b"EncryptionType", i32(0))
    stamp = ext.add(b"CreationTimeStamp")
    for key, val in CREATION_STAMP:
        stamp.add(key.encode(), i32(val))
    ext.add(b"Creator", string(CREATOR))
    info = ext.add(b"SceneInfo", object_name("GlobalInfo", "SceneInfo"), string("UserData"))
    info.add(b"Type", string("UserData"))
    info.add(b"Version", i32(100))
    meta = info.add(b"MetaData")
    meta.add(b"Version", i32(100))
    for key in ("Title", "Subject", "Author", "Keywords", "Revision", "Comment"):
        meta.add(key.encode(), string(""))
    p70 = p_node(info)
    for key in ("ApplicationVendor", "ApplicationName"):
        prop(p70, f"Original|{key}", "KString", "", "", string("lazyrig"))
    prop(p70, "Original|ApplicationVersion", "KString", "", "", string("1"))
    return [ext, Node(b"FileId", [raw(FILE_ID)]), Node(b"CreationTime", [string(CREATION_TIME)]),
            Node(b"Creator", [string(CREATOR)])]


def global_settings(rigged: RiggedMesh, fps: float, stop: int) -> Node:
    """GlobalSettings: the input's axes and unit, the frame rate and the time span."""
    (up, up_sign), (front, front_sign), (coord, coord_sign) = axis_system(rigged.up_axis)
    cm_per_unit = float(rigged.unit_scale_m) * CM_PER_M
    gs = Node(b"GlobalSettings")
    gs.add(b"Version", i32(1000))
    p70 = p_node(gs)
    for key, val in (("UpAxis", up), ("UpAxisSign", up_sign), ("FrontAxis", front),
                     ("FrontAxisSign", front_sign), ("CoordAxis", coord),
                     ("CoordAxisSign", coord_sign), ("OriginalUpAxis", up),
                     ("OriginalUpAxisSign", up_sign)):
        prop(p70, key, "int", "Integer", "", i32(val))
    prop(p70, "UnitScaleFactor", "double", "Number", "", f64(cm_per_unit))
    prop(p70, "OriginalUnitScaleFactor", "double", "Number", "", f64(cm_per_unit))
    prop_vec(p70, "AmbientColor", "ColorRGB", (0, 0, 0), "")
    prop(p70, "DefaultCamera", "KString", "", "", string("Producer Perspective"))
    prop(p70, "TimeMode", "enum", "", "", i32(time_mode(fps)))
    prop(p70, "TimeProtocol", "enum", "", "", i32(2))
    prop(p70, "SnapOnFrameMode", "enum", "", "", i32(0))
    prop(p70, "TimeSpanStart", "KTime", "Time", "", i64(0))
    prop(p70, "TimeSpanStop", "KTime", "Time", "", i64(stop))
    prop(p70, "CustomFrameRate", "double", "Number", "", f64(fps))
    prop(p70, "CurrentTimeMarker", "int", "Integer", "", i32(-1))
    return gs


def documents(document_id: int, clip_name: str) -> list[Node]:
    """Documents (one Scene, its active stack named) and the empty References."""
    docs = Node(b"Documents")
    docs.add(b"Count", i32(1))
    doc = docs.add(b"Document", i64(document_id), string("Scene"), string("Scene"))
    p70 = p_node(doc)
    prop(p70, "SourceObject", "object", "", "")
    prop(p70, "ActiveAnimStackName", "KString", "", "", string(clip_name))
    doc.add(b"RootNode", i64(0))
    return [docs, Node(b"References")]


def definitions(objects: Node) -> Node:
    """Definitions: object counts per type, as the SDK writes them."""
    counts: dict[bytes, int] = {}
    for node in objects.children:
        counts[node.name] = counts.get(node.name, 0) + 1
    defs = Node(b"Definitions")
    defs.add(b"Version", i32(100))
    defs.add(b"Count", i32(sum(counts.values()) + 1))
    defs.add(b"ObjectType", string("GlobalSettings")).add(b"Count", i32(1))
    for name, count in counts.items():
        defs.add(b"ObjectType", string(name)).add(b"Count", i32(count))
    return defs


def takes(clips, clip_name: str) -> Node:
    """Takes: the current one and one Take per clip with its time span."""
    node = Node(b"Takes")
    node.add(b"Current", string(clip_name))
    for clip in clips:
        take = node.add(b"Take", string(clip.name))
        take.add(b"FileName", string(clip.name.replace(" ", "_") + ".tak"))
        take.add(b"LocalTime", i64(0), i64(clip.stop))
        take.add(b"ReferenceTime", i64(0), i64(clip.stop))
    return node
