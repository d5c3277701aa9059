"""Navigation of Blender shader node trees apart from the readers that turn nodes into numbers
(`materials`, `world`): `follow` finds where the value of an input socket comes from the way
Cycles finds it, through reroutes, muted nodes, muted or invalid links and node groups nested to
any depth, and hands back the source node's output with the stack of Group nodes it lies in, so a
reader reads that node's own inputs in the same group context.
"""
from __future__ import annotations

import warnings as _warnings
from dataclasses import dataclass

import bpy

# Bounds that make the walk cycle-proof: Blender refuses recursive groups and marks cyclic links
# invalid, so real trees stay far below these.
MAX_HOPS = 4096
MAX_GROUP_DEPTH = 64

_REROUTE = 'NodeReroute'
_GROUP_INPUT = 'NodeGroupInput'
_GROUP_OUTPUT = 'NodeGroupOutput'


@dataclass(frozen=True)
class Socket:
    """An input socket of some node tree, seen from inside `groups` (the Group nodes it lies in,
    outermost first; empty for the material's or world's own tree)."""
    socket: bpy.types.NodeSocket
    groups: tuple = ()

    @property
    def name(self) -> str:
        return self.socket.name

    @property
    def node(self) -> bpy.types.Node:
        return self.socket.node


@dataclass(frozen=True)
class Source:
    """Where an input socket's value comes from.

    Linked: `output` is the output socket of the node that computes the value, inside `groups`.
    Unlinked (`output` None): the value is the `default_value` of `holder`, or 0 where `holder` is
    None (then `reason` says why).
    """
    output: bpy.types.NodeSocket | None
    groups: tuple = ()
    holder: bpy.types.NodeSocket | None = None
    reason: str = ""

    @property
    def is_linked(self) -> bool:
        return self.output is not None

    @property
    def node(self) -> bpy.types.Node | None:
        return self.output.node if self.output is not None else None

    def input(self, key: str | int) -> Socket:
        """The source node's input `key` (name or index), in the source's group context."""
        return Socket(self.node.inputs[key], self.groups)


def follow(start: Socket) -> Source:
    """The source of `start`'s value, found as Cycles 5.0.1 finds it (each rule rendered there).

    A link is used only if it is valid, not muted and joins available sockets. Reroutes and muted
    nodes pass on along their internal link. A Group node's output leads to the matching input of
    the active Group Output in its tree, and the Group node is pushed on `groups`; a Group Input
    there pops it and leads back to the matching input of that Group node, which goes on along
    its own link. A chain that ends without a usable link (at `start`, or at a reroute or muted
    node with nothing linked into its passthrough) is worth the default value of the last socket
    on the way that holds one: `start`, or the Group Output or Group node input it passed last.
    A group without a tree or without an active Group Output gives 0 (no closure for shaders).
    Values cross group sockets unconverted: Cycles 5.0 inlines groups before it converts types,
    so a colour through a Float group socket stays a colour.
    """
    socket, groups, holder = start.socket, start.groups, start.socket
    for _ in range(MAX_HOPS):
        link = _usable_link(socket)
        if link is None:
            return Source(None, groups, holder)
        output, node = link.from_socket, link.from_node
        if node.bl_idname == _REROUTE:
            socket = node.inputs[0]
        elif node.mute:
            socket = next((l.from_socket for l in node.internal_links
                           if l.to_socket == output), None)
            if socket is None:
                return Source(None, groups, holder)
        elif is_group(node):
            if len(groups) >= MAX_GROUP_DEPTH:
                return Source(None, groups, None,
                              f"groups nested deeper than {MAX_GROUP_DEPTH}: 0 used")
            inner = _group_output_socket(node, output)
            if inner is None:
                return Source(None, groups, None, _empty_group_reason(node, output))
            groups = groups + (node,)
            socket = holder = inner
        elif node.bl_idname == _GROUP_INPUT:
            if not groups:
                return Source(None, groups, holder)
            outer = _by_identifier(groups[-1].inputs, output.identifier)
            groups = groups[:-1]
            if outer is None:
                return Source(None, groups, None,
                              f"group input '{output.name}' not found: 0 used")
            socket = holder = outer
        else:
            return Source(output, groups)
    return Source(None, groups, holder)  # only a cycle runs this long: read it as unlinked


def is_group(node: bpy.types.Node) -> bool:
    return node.bl_idname == 'ShaderNodeGroup' or isinstance(node, bpy.types.NodeCustomGroup)


def active_group_output(tree: bpy.types.NodeTree | None) -> bpy.types.Node | None:
    """The Group Output Cycles reads: the one flagged active (Blender keeps exactly one so)."""
    if tree is None:
        return None
    return next((n for n in tree.nodes
                 if n.bl_idname == _GROUP_OUTPUT and n.is_active_output), None)


def active_output(tree: bpy.types.NodeTree, kind: str) -> bpy.types.Node | None:
    """The Material/World Output node Cycles renders: targeting All or Cycles first, then the
    active one."""
    outputs = [n for n in tree.nodes if n.bl_idname == kind]
    ranked = sorted(outputs, key=lambda n: (
        getattr(n, "target", 'ALL') not in {'ALL', 'CYCLES'},
        not getattr(n, "is_active_output", False)))
    return ranked[0] if ranked else None


def uses_nodes(datablock) -> bool:
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore", DeprecationWarning)  # use_nodes goes away in 6.0
        return bool(getattr(datablock, "use_nodes", True))


def node_label(node: bpy.types.Node) -> str:
    """How warnings name a node: its type, and its name where that differs."""
    kind = node.bl_label if hasattr(node, "bl_label") else node.bl_idname
    return f"{kind} node '{node.name}'" if node.name != kind else f"{kind} node"


def _usable_link(socket: bpy.types.NodeSocket) -> bpy.types.NodeLink | None:
    # Cycles connects a link only when it is valid (not part of a cycle, types compatible), not
    # muted, and both its sockets are available.
    if not socket.is_linked:
        return None
    link = socket.links[0]
    if (not link.is_valid or link.is_muted or _unavailable(link.from_socket)
            or _unavailable(link.to_socket)):
        return None
    return link


def _unavailable(socket: bpy.types.NodeSocket) -> bool:
    return bool(getattr(socket, "is_unavailable", not getattr(socket, "enabled", True)))


def _group_output_socket(group_node, output) -> bpy.types.NodeSocket | None:
    group_output = active_group_output(group_node.node_tree)
    if group_output is None:
        return None
    return _by_identifier(group_output.inputs, output.identifier)


def _empty_group_reason(group_node, output) -> str:
    tree = group_node.node_tree
    where = (f"{node_label(group_node)} has no node tree" if tree is None else
             f"{node_label(group_node)}: group '{tree.name}' has no active Group Output" if
             active_group_output(tree) is None else
             f"{node_label(group_node)}: group '{tree.name}' has no output '{output.name}'")
    return f"{where}: '{output.name}' read as 0, as Cycles reads it"


def _by_identifier(sockets, identifier: str) -> bpy.types.NodeSocket | None:
    # Group sockets match by identifier ("Socket_3"): names may repeat or be renamed.
    return next((s for s in sockets if s.identifier == identifier), None)
