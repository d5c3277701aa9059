"""Navigation of Blender shader node trees: where the value of an input socket comes from, found
the way Cycles finds it, apart from the readers that turn nodes into numbers (`materials`,
`world`).

`follow` walks a link back through reroutes and muted nodes (their internal links), skips links
that are muted, invalid or from/to unavailable sockets, and enters and leaves node groups: a Group
node's output leads to the matching input of the active Group Output inside its tree, and a Group
Input there leads back to the matching input of that Group node outside, which goes on along its
own link or gives its own default value. The group nodes passed on the way in are kept as a stack
(`groups`, outermost first), so nested groups of any depth resolve their Group Inputs to the right
Group node, and the readers carry that stack on with every socket of a node they read.

What an unlinked chain is worth follows Cycles 5.0.1 (each case rendered and checked there): a
chain that ends without a usable link (at the socket itself, or at a reroute or muted node with
nothing linked into its passthrough) gives the default value of the last socket on the way that
holds one: the socket it started from, or the Group Output or Group node input it passed last; a
group without a tree or without an active Group Output gives 0 (no closure for shaders). Values cross group sockets unconverted (a colour through a Float group socket
stays a colour in Cycles 5.0, which inlines groups before it converts types).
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
    """The source of `start`'s value (see the module docstring for the rules)."""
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
                return Source(None, groups, None, f"groups nested deeper than {MAX_GROUP_DEPTH}")
            inner = _group_output_socket(node, output)
            if inner is None:
                return Source(None, groups, None,
                              f"{node_label(node)} has no node tree or no active Group Output "
                              f"for '{output.name}': 0 used, as Cycles does")
            groups = groups + (node,)
            socket = holder = inner
        elif node.bl_idname == _GROUP_INPUT:
            if not groups:
                return Source(None, groups, holder)
            outer = _by_identifier(groups[-1].inputs, output.identifier)
            groups = groups[:-1]
            if outer is None:
                return Source(None, groups, None, f"group input '{output.name}' not found")
            socket = holder = outer
        else:
            return Source(output, groups)
    return Source(None, groups, holder)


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


def _by_identifier(sockets, identifier: str) -> bpy.types.NodeSocket | None:
    # Group sockets match by identifier ("Socket_3"): names may repeat or be renamed.
    return next((s for s in sockets if s.identifier == identifier), None)
