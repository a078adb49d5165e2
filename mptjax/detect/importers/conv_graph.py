"""A network's convolutions as a graph, matched between an ONNX export and the Flax model.

Exporters write convolutions in orders of their own (mmdeploy's YOLOX puts each CSP block's
short branch before its main one, and the head's branches in another order), so a weight file's
convolutions are mapped to the model's by their place in the network, never by their order in
the file: each convolution is described by its kernel (shape, groups, stride) and by where its
input comes from -- the convolutions upstream, in the order a channel concatenation puts them,
any other operation (activations, additions, pooling, resizing, the Focus stem's slicing or
reshaping) merging its inputs' sources. Both graphs are refined by Weisfeiler-Lehman colour
refinement (a convolution's colour from its kernel, its sources' colours and its consumers'),
and convolutions of the same final colour are the same layer. What is left ambiguous or
unmatched is an error naming it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

Sources = tuple[frozenset, ...]      # a value's upstream convolutions: one set per concatenated part


class ConvGraph(NamedTuple):
    """kernels[i]: (out, in / groups, kh, kw, groups, stride) of convolution i; inputs[i]: the
    sources of its input (``Sources``, convolution indices)."""

    kernels: tuple[tuple[int, ...], ...]
    inputs: tuple[Sources, ...]


def sources_of(inputs: Sequence, concatenates: bool, conv: int | None, known: Callable) -> Sources:
    """One operation's output sources: a convolution's (``conv``) is itself; a channel
    concatenation's its inputs' parts in order; anything else's the union of its inputs'."""
    if conv is not None:
        return (frozenset({conv}),)
    parts = [known(name) for name in inputs]
    if concatenates:
        return tuple(part for sources in parts for part in sources)
    merged = frozenset().union(*(part for sources in parts for part in sources))
    return (merged,) if merged else ()


def onnx_conv_graph(nodes: Sequence, kernel_of: Callable) -> tuple[ConvGraph, list]:
    """An ONNX graph's nodes (any order) -> (its ``ConvGraph``, the Conv nodes by index).
    kernel_of(node) -> (out, in / groups, kh, kw, groups, stride). A channel Concat (axis 1) keeps
    its parts; a Concat on another axis merges them."""
    producer = {out: node for node in nodes for out in node.outputs}
    order, seen = [], set()
    for start in nodes:                                  # depth-first post-order: producers first
        stack = [(start, False)]
        while stack:
            node, expanded = stack.pop()
            if id(node) in seen and not expanded:
                continue
            if expanded:
                order.append(node)
                continue
            seen.add(id(node))
            stack.append((node, True))
            stack.extend((producer[name], False) for name in node.inputs
                         if name in producer and id(producer[name]) not in seen)
    convs = [node for node in order if node.op == "Conv"]
    index = {id(node): i for i, node in enumerate(convs)}
    value: dict[str, Sources] = {}
    inputs: list[Sources] = [()] * len(convs)
    for node in order:
        if node.op == "Conv":
            inputs[index[id(node)]] = value.get(node.inputs[0], ())
        out = sources_of(node.inputs, node.op == "Concat" and node.attrs.get("axis", 0) == 1,
                         index.get(id(node)), lambda name: value.get(name, ()))
        for name in node.outputs:
            value[name] = out
    return ConvGraph(tuple(kernel_of(node) for node in convs), tuple(inputs)), convs


def jaxpr_conv_graph(jaxpr, kernels: Sequence[tuple[int, ...]], marker: str) -> ConvGraph:
    """The model's ``ConvGraph`` from its jaxpr, in which convolution i's input passes through an
    identity call named ``f"{marker}in_{i}"`` and its output through one named
    ``f"{marker}out_{i}"`` (kernels: theirs, by index)."""
    value: dict = {}
    inputs: list[Sources] = [()] * len(kernels)
    known = lambda var: () if hasattr(var, "val") else value.get(var, ())    # noqa: E731 (literals: ())
    for eqn in jaxpr.eqns:
        name = str(eqn.params.get("name", ""))
        if name.startswith(marker + "in_"):
            out = inputs[int(name[len(marker) + 3:])] = known(eqn.invars[0])
        elif name.startswith(marker + "out_"):
            out = (frozenset({int(name[len(marker) + 4:])}),)
        else:
            channels = eqn.primitive.name == "concatenate" and eqn.params["dimension"] == eqn.outvars[0].aval.ndim - 1
            out = sources_of(eqn.invars, channels, None, known)
        for var in eqn.outvars:
            value[var] = out
    return ConvGraph(tuple(kernels), tuple(inputs))


def _refined(graphs: Sequence[ConvGraph]) -> list[list[int]]:
    """Joint colour refinement of ``graphs``: per graph, each convolution's final colour."""
    consumers = []
    for g in graphs:
        users: list[list] = [[] for _ in g.kernels]
        for i, parts in enumerate(g.inputs):
            for position, part in enumerate(parts):
                for j in part:
                    users[j].append((i, position, len(parts)))
        consumers.append(users)
    palette: dict = {}
    colours = [[palette.setdefault(("kernel", k), len(palette)) for k in g.kernels] for g in graphs]
    classes = len(palette)
    while True:
        palette = {}
        new = []
        for g, users, colour in zip(graphs, consumers, colours, strict=True):
            new.append([palette.setdefault((colour[i],
                                            tuple(tuple(sorted(colour[j] for j in part)) for part in g.inputs[i]),
                                            tuple(sorted((colour[u], p, n) for u, p, n in users[i]))), len(palette))
                        for i in range(len(g.kernels))])
        colours = new
        if len(palette) == classes:
            return colours
        classes = len(palette)


def match(source: ConvGraph, model: ConvGraph) -> list[int]:
    """For each of the model's convolutions, the index of the source's that is the same layer.
    ValueError saying what does not map: a count that differs, a convolution of the model with no
    counterpart, or convolutions the graph cannot tell apart."""
    if len(source.kernels) != len(model.kernels):
        raise ValueError(f"{len(source.kernels)} convolutions where the model has {len(model.kernels)}")
    theirs, ours = _refined([source, model])
    by_colour: dict[int, list[int]] = {}
    for i, colour in enumerate(theirs):
        by_colour.setdefault(colour, []).append(i)
    mapping = []
    for i, colour in enumerate(ours):
        found = by_colour.get(colour, [])
        if len(found) != 1:
            what = "no convolution" if not found else f"{len(found)} convolutions that the graph cannot tell apart"
            raise ValueError(f"the model's convolution {i} (kernel {model.kernels[i]}) matches {what}")
        mapping.append(found[0])
    return mapping
