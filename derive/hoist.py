"""Hoist the parameter-only subexpressions of a generated C kernel body.

A kernel body (:meth:`derive.codegen.Kernel.render`) is a list of
``const double t = EXPR;`` definitions and ``out[i] = EXPR;`` assignments in
the small C subset the SymPy printer emits: numbers, names, ``name[i]``,
calls ``f(a, b)``, unary ``-``, binary ``+ - * /`` and parentheses.  C
groups ``a + b + c`` as ``(a + b) + c``; :func:`parse` builds exactly that
tree, so every subtree is a value the compiled kernel computes.

A subtree whose leaves are all parameters (or numbers) is the same number for
every call with the same parameters.  :class:`Hoister` moves each maximal one
into a per-robot array ``k`` (computed once by ``sr<n>_constants(p, k)``) and
puts ``k[i]`` in its place.  The compiled expression tree is otherwise
unchanged, and the hoisted subtree is the same text compiled with the same
flags (``-ffp-contract=off``, so no fused multiply-add can straddle the cut):
the hoisted kernel's outputs equal the plain kernel's bit for bit.  Only
prefixes of a left-associated chain are subtrees: in ``J2 + m2*b2 + x`` the
pair ``J2 + m2*b2`` is hoisted, in ``x + J2 + m2*b2`` nothing is.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

_TOKEN = re.compile(r"\s*(?:(\d+\.\d*(?:e[-+]?\d+)?|\d+(?:e[-+]?\d+)?)|([A-Za-z_]\w*)|(.))")


@dataclass
class Node:
    """One node of a parsed C expression.

    Attributes
    ----------
    kind : str
        ``"num"``, ``"name"``, ``"index"`` (``a[i]``), ``"call"``, ``"neg"``,
        ``"bin"`` or ``"paren"``.
    start, end : int
        Span of the node in the expression text (``text[start:end]``).
    children : list of Node
    name : str
        Identifier of a ``name``/``index``/``call`` node.
    """

    kind: str
    start: int
    end: int
    children: list = field(default_factory=list)
    name: str = ""


def _tokens(text: str) -> list[tuple[str, str, int, int]]:
    """``(kind, value, start, end)`` tokens of ``text``: kinds ``num``, ``name``, ``op``."""
    out, pos = [], 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            if text[pos:].strip() == "":
                break
            raise ValueError(f"cannot tokenize {text[pos:]!r}")
        kind = "num" if m.group(1) else "name" if m.group(2) else "op"
        value = m.group(m.lastindex)
        out.append((kind, value, m.start(m.lastindex), m.end()))
        pos = m.end()
    return out


def parse(text: str) -> Node:
    """Parse a C expression of the printer's subset with C's precedence and left associativity.

    Raises
    ------
    ValueError
        On anything outside the subset (the caller then leaves the kernel as it is).
    """
    toks = _tokens(text)
    i = 0

    def peek(value=None):
        if i < len(toks) and (value is None or toks[i][1] == value):
            return toks[i]
        return None

    def take(value=None):
        nonlocal i
        t = peek(value)
        if t is None:
            raise ValueError(f"expected {value!r} at token {i} of {text!r}")
        i += 1
        return t

    def primary() -> Node:
        t = take()
        kind, value, start, _ = t
        if kind == "num":
            return Node("num", start, t[3])
        if kind == "name":
            if peek("("):
                take("(")
                args = [additive()]
                while peek(","):
                    take(",")
                    args.append(additive())
                end = take(")")[3]
                return Node("call", start, end, args, value)
            if peek("["):
                take("[")
                idx = take()
                if idx[0] != "num":
                    raise ValueError(f"non-constant index in {text!r}")
                end = take("]")[3]
                return Node("index", start, end, [], value)
            return Node("name", start, t[3], [], value)
        if value == "(":
            inner = additive()
            end = take(")")[3]
            return Node("paren", start, end, [inner])
        raise ValueError(f"unexpected {value!r} in {text!r}")

    def unary() -> Node:
        t = peek("-")
        if t is not None:
            take("-")
            operand = unary()
            return Node("neg", t[2], operand.end, [operand])
        return primary()

    def binary(sub, ops) -> Node:
        left = sub()
        while peek() is not None and peek()[1] in ops:
            take()
            right = sub()
            left = Node("bin", left.start, right.end, [left, right])
        return left

    def multiplicative() -> Node:
        return binary(unary, ("*", "/"))

    def additive() -> Node:
        return binary(multiplicative, ("+", "-"))

    tree = additive()
    if i != len(toks):
        raise ValueError(f"trailing tokens in {text!r}")
    return tree


class Hoister:
    """The per-robot constants of one kernel set, shared by its kernels.

    Parameters
    ----------
    params : iterable of str
        The parameter names (the kernel's ``p`` inputs).
    array : str
        C name of the constants array in the kernels, ``k``.

    Attributes
    ----------
    entries : list of str
        C expression of ``k[i]``, in terms of parameters and earlier entries.
    """

    def __init__(self, params, array: str = "k"):
        self.params = set(params)
        self.array = array
        self.entries: list[str] = []
        self._index: dict[str, int] = {}

    def _entry(self, text: str) -> str:
        """``k[i]`` for the constant expression ``text`` (deduplicated by text)."""
        if text not in self._index:
            self._index[text] = len(self.entries)
            self.entries.append(text)
        return f"{self.array}[{self._index[text]}]"

    def kernel(self, defs: list[tuple[str, str]], outputs: list[tuple[str, str]]):
        """Hoist the constant subtrees of one kernel body.

        Parameters
        ----------
        defs : list of (name, expr)
            ``const double name = expr;`` in order.
        outputs : list of (lhs, expr)
            ``lhs = expr;`` in order.

        Returns
        -------
        defs, outputs
            The same lists with constant definitions dropped (their uses now
            read ``k``) and constant subtrees replaced by ``k[i]``.
        """
        const: dict[str, str] = {}  # temporary -> its k[i]
        new_defs = []
        for name, expr in defs:
            text, whole = self._rewrite(expr, const)
            if whole is not None:
                const[name] = whole
            else:
                new_defs.append((name, text))
        new_outputs = []
        for lhs, expr in outputs:
            text, whole = self._rewrite(expr, const)
            new_outputs.append((lhs, text if whole is None else whole))
        return new_defs, new_outputs

    def _rewrite(self, expr: str, const: dict[str, str]) -> tuple[str, str | None]:
        """``expr`` with its maximal constant subtrees as ``k[i]``; and ``k[i]`` if all of it is constant."""
        tree = parse(expr)
        edits: list[tuple[int, int, str]] = []  # (start, end, replacement), disjoint

        def is_const(node: Node) -> bool:
            if node.kind == "num":
                return True
            if node.kind == "name":
                return node.name in self.params or node.name in const
            if node.kind == "index":
                return False
            return all(is_const(c) for c in node.children)

        def has_param(node: Node) -> bool:
            if node.kind == "name":
                return node.name in self.params or node.name in const
            return any(has_param(c) for c in node.children)

        def text_of(node: Node) -> str:
            """The node's source text with constant temporaries read from k."""
            out, pos = [], node.start
            for kind, value, start, end in _tokens(expr[node.start:node.end]):
                start, end = start + node.start, end + node.start
                out.append(expr[pos:start])
                out.append(const[value] if kind == "name" and value in const else value)
                pos = end
            return "".join(out)

        def visit(node: Node) -> None:
            if is_const(node) and has_param(node):
                if node.kind == "name":
                    if node.name in const:
                        edits.append((node.start, node.end, const[node.name]))
                    return  # a bare parameter stays a load of p
                if node.kind == "paren":
                    visit(node.children[0])
                    return
                edits.append((node.start, node.end, self._entry(text_of(node))))
                return
            for c in node.children:
                visit(c)

        root = tree.children[0] if tree.kind == "paren" else tree
        if is_const(root) and has_param(root):
            if root.kind == "name" and root.name in self.params:
                return expr, self._entry(root.name)
            if root.kind == "name":
                return expr, const[root.name]
            return expr, self._entry(text_of(root))
        visit(tree)
        out, pos = [], 0
        for start, end, rep in sorted(edits):
            out.append(expr[pos:start])
            out.append(rep)
            pos = end
        out.append(expr[pos:])
        return "".join(out), None
