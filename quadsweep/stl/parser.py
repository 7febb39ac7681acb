"""Parse spec files and formulas into the AST: Lark grammar, definitions, type checks.

Errors are :class:`SpecError` (bad input: an ``errors.InputError``) naming the line and column, showing the
line with a caret, and saying what was expected. Everything is checked before any
evaluation: syntax, types (a formula where a term is needed and vice versa), unknown
names, arity, window bounds (constant, ``a <= b``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from quadsweep.stl import ast as A
from quadsweep.stl.errors import InputError
from quadsweep.stl.fold import fold


@functools.cache
def _grammar() -> Lark:
    """The LALR parser, built on first use: building its tables at import would tax every
    command that never parses a formula."""
    return Lark(
        (Path(__file__).with_name("grammar.lark")).read_text(),
        parser="lalr",
        start=["start", "expr_start"],
        propagate_positions=True,
        maybe_placeholders=True,
    )


TIME_SIGNAL = A.TIME_SIGNAL
BUILTINS = {"abs": 1, "min": 2, "max": 2, "ite": 3}
_TOKEN_NAMES = {
    "RPAR": "')'",
    "LPAR": "'('",
    "RSQB": "']'",
    "LSQB": "'['",
    "COMMA": "','",
    "NAME": "a name",
    "NUMBER": "a number",
    "MINUS": "'-'",
    "PLUS": "'+'",
    "STAR": "'*'",
    "SLASH": "'/'",
    "BANG": "'!'",
    "EQUAL": "'='",
    "CMPOP": "a comparison",
    "U": "'U'",
    "UAVG": "'Uavg'",
    "LBRACE": "'{'",
    "RBRACE": "'}'",
    "AMPERSAND": "'&'",
    "VBAR": "'|'",
    "$END": "end of input",
    "MAX": "'Max'",
    "MIN": "'Min'",
    "FORALL": "'Forall'",
    "EXISTS": "'Exists'",
    "INF": "'inf'",
    "TRUE": "'true'",
    "FALSE": "'false'",
}


class SpecError(InputError):
    """A malformed spec or formula, located in its source text."""


def _located(text: str, line: int, column: int, message: str, origin: str) -> SpecError:
    lines = text.splitlines() or [""]
    src = lines[line - 1] if 0 < line <= len(lines) else ""
    where = f"{origin}:" if origin else ""
    return SpecError(f"{where}line {line}, column {column}: {message}\n  {src}\n  {' ' * (column - 1)}^")


def _syntax_error(text: str, exc: UnexpectedInput, origin: str) -> SpecError:
    if isinstance(exc, UnexpectedToken):
        expected = sorted(_TOKEN_NAMES.get(t, t) for t in exc.expected if not t.startswith("__"))
        got = "end of input" if exc.token.type == "$END" else repr(str(exc.token))
        msg = f"unexpected {got}; expected one of: {', '.join(expected)}"
    elif isinstance(exc, UnexpectedCharacters):
        msg = f"unexpected character {exc.char!r}"
    elif isinstance(exc, UnexpectedEOF):
        msg = "unexpected end of input"
    else:
        msg = str(exc)
    line = max(getattr(exc, "line", 1) or 1, 1)
    column = max(getattr(exc, "column", 1) or 1, 1)
    return _located(text, line, column, msg, origin)


@dataclass(frozen=True)
class _Aggregator:
    """``Max e`` / ``Forall f`` outside On: only valid as the left operand of U."""

    agg: str
    operand: A.Node


@dataclass(frozen=True)
class _Def:
    params: tuple[str, ...]
    body: Tree


@dataclass
class Spec:
    """A built spec: parameter values, declared signals, exported properties."""

    params: dict[str, float]
    signals: tuple[str, ...]
    exports: dict[str, A.Node]
    source: str = ""
    defs: dict[str, _Def] = field(default_factory=dict, repr=False)


class _Builder:
    def __init__(self, text: str, origin: str, params: dict[str, float], signals: set[str] | None):
        self.text, self.origin = text, origin
        self.params = dict(params)
        self.signals = signals  # None: any name that is not a definition is a signal
        self.defs: dict[str, _Def] = {}
        self.used_signals: set[str] = set()
        self.depth = 0

    def error(self, tree, message: str) -> SpecError:
        meta = getattr(tree, "meta", None)
        line = getattr(tree, "line", None) or getattr(meta, "line", 1) or 1
        column = getattr(tree, "column", None) or getattr(meta, "column", 1) or 1
        return _located(self.text, line, column, message, self.origin)

    # -- typed builders -------------------------------------------------------------------
    def term(self, tree, env) -> A.Term:
        node = self.build(tree, env)
        if isinstance(node, A.Formula):
            raise self.error(tree, "expected a term (a number or signal), found a formula")
        if isinstance(node, _Aggregator):
            raise self.error(tree, f"'{node.agg.capitalize()}' needs On[a,b] before it or U after it")
        return node

    def formula(self, tree, env) -> A.Formula:
        node = self.build(tree, env)
        if isinstance(node, A.Term):
            raise self.error(tree, "expected a formula (true/false), found a term")
        if isinstance(node, _Aggregator):
            raise self.error(tree, f"'{node.agg.capitalize()}' needs On[a,b] before it or U after it")
        return node

    def constant(self, tree, env, what: str) -> float:
        node = fold(self.term(tree, env))
        if not isinstance(node, A.Const):
            raise self.error(tree, f"{what} must be a constant expression")
        return node.value

    def window(self, tree, env) -> tuple[float, float]:
        lo_tree, hi_tree = tree.children
        a = self.constant(lo_tree, env, "a window bound")
        b = self.constant(hi_tree, env, "a window bound")
        if not (math.isfinite(a) and math.isfinite(b)):
            raise self.error(tree, f"window bounds must be finite, got [{a}, {b}]")
        if a > b:
            raise self.error(tree, f"empty window [{a}, {b}]: expected a <= b")
        return a, b

    # -- the tree walk ------------------------------------------------------------------
    def build(self, tree, env):
        if isinstance(tree, Token):
            raise self.error(tree, f"unexpected {tree!s}")
        kind = tree.data
        ch = tree.children
        match kind:
            case "number":
                return A.Const(float(ch[0]))
            case "inf":
                return A.Const(math.inf)
            case "true":
                return A.BoolConst(True)
            case "false":
                return A.BoolConst(False)
            case "name":
                return self.name(tree, str(ch[0]), env)
            case "call":
                return self.call(tree, str(ch[0]), [c for c in ch[1:] if c is not None], env)
            case "add" | "sub" | "mul" | "div":
                fn = {"add": "+", "sub": "-", "mul": "*", "div": "/"}[kind]
                return A.Apply(fn, (self.term(ch[0], env), self.term(ch[1], env)))
            case "neg":
                return A.Apply("neg", (self.term(ch[0], env),))
            case "compare":
                return A.Compare(str(ch[1]), self.term(ch[0], env), self.term(ch[2], env))
            case "not_":
                return A.Not(self.formula(ch[0], env))
            case "and_":
                return A.And(self.formula(ch[0], env), self.formula(ch[1], env))
            case "or_":
                return A.Or(self.formula(ch[0], env), self.formula(ch[1], env))
            case "implies":
                return A.implies(self.formula(ch[0], env), self.formula(ch[1], env))
            case "on":
                a, b = self.window(ch[0], env)
                agg = str(ch[1].children[0]).lower()
                if agg in ("max", "min"):
                    return A.AggOn(agg, a, b, self.term(ch[2], env))
                return A.LogicOn(agg, a, b, self.formula(ch[2], env))
            case "globally" | "eventually":
                a, b = self.window(ch[0], env)
                make = A.globally if kind == "globally" else A.eventually
                return make(a, b, self.formula(ch[1], env))
            case "lookup":
                a = self.constant(ch[0], env, "a Lookup offset")
                operand = self.build(ch[2], env)
                if isinstance(operand, A.Formula):
                    default = self.formula(ch[1], env)
                    if not isinstance(default, A.BoolConst):
                        raise self.error(ch[1], "the default of a formula Lookup must be true or false")
                    return A.lookup(a, default.value, operand)
                return A.lookup(a, self.constant(ch[1], env, "a Lookup default"), self.term(ch[2], env))
            case "aggregator":
                agg = str(ch[0].children[0]).lower()
                operand = self.term(ch[1], env) if agg in ("max", "min") else self.formula(ch[1], env)
                return _Aggregator(agg, operand)
            case "until":
                return self.until(tree, env)
        raise self.error(tree, f"unsupported construct {kind}")  # pragma: no cover

    def until(self, tree, env):
        left_tree, op, default_tree, window_tree, right_tree = tree.children
        a, b = self.window(window_tree, env)
        cond = self.formula(right_tree, env)
        left = self.build(left_tree, env)
        default = None if default_tree is None else default_tree.children[0]
        if str(op.children[0]) == "Uavg":
            if default is not None:
                raise self.error(default_tree, "Uavg takes no default")
            return A.AvgUntil(self.formula(left_tree, env), a, b, cond)
        if isinstance(left, _Aggregator):
            if left.agg in ("max", "min"):
                if default is None:
                    raise self.error(op, "an aggregate until on a term needs a default: U{d}[a,b]")
                d = self.constant(default, env, "the default")
                return A.AggUntil(left.agg, a, b, d, left.operand, cond)
            d = False if default is None else self.bool_constant(default, env)
            return A.LogicUntil(left.agg, a, b, d, left.operand, cond)
        if isinstance(left, A.Term):
            if default is None:
                raise self.error(op, "a timepoint until on a term needs a default: U{d}[a,b]")
            return A.TimeUntil(left, a, b, self.constant(default, env, "the default"), cond)
        if default is None:
            return A.until(a, b, left, cond)
        return A.SampleUntil(left, a, b, self.bool_constant(default, env), cond)

    def bool_constant(self, tree, env) -> bool:
        node = self.formula(tree, env)
        if not isinstance(node, A.BoolConst):
            raise self.error(tree, "the default of a formula until must be true or false")
        return node.value

    def name(self, tree, name: str, env):
        if name in env:
            return env[name]
        if name in self.params:
            return A.Const(self.params[name])
        if name in self.defs:
            return self.call(tree, name, [], env)
        if name in BUILTINS:
            raise self.error(tree, f"'{name}' is a function and needs arguments")
        if name == TIME_SIGNAL or self.signals is None or name in self.signals:
            self.used_signals.add(name)
            return A.Signal(name)
        known = sorted(set(self.signals) | {TIME_SIGNAL})
        raise self.error(tree, f"unknown name '{name}'; signals are {', '.join(known)}")

    def call(self, tree, name: str, args: list, env):
        if name in BUILTINS:
            if len(args) != BUILTINS[name]:
                raise self.error(tree, f"{name}() takes {BUILTINS[name]} argument(s), got {len(args)}")
            if name == "ite":
                return A.Ite(self.formula(args[0], env), self.term(args[1], env), self.term(args[2], env))
            return A.Apply(name, tuple(self.term(a, env) for a in args))
        if name not in self.defs:
            raise self.error(tree, f"unknown definition '{name}'")
        d = self.defs[name]
        if len(args) != len(d.params):
            raise self.error(tree, f"{name}() takes {len(d.params)} argument(s), got {len(args)}")
        bound = {p: self.build(a, env) for p, a in zip(d.params, args, strict=True)}
        self.depth += 1
        if self.depth > 100:
            raise self.error(tree, f"definition '{name}' expands recursively")
        try:
            return self.build(d.body, bound)
        finally:
            self.depth -= 1


def _parse(text: str, start: str, origin: str) -> Tree:
    try:
        return _grammar().parse(text, start=start)
    except UnexpectedInput as exc:
        raise _syntax_error(text, exc, origin) from None


def parse_formula(
    text: str, signals: set[str] | None = None, params: dict[str, float] | None = None
) -> A.Node:
    """One term or formula; names are parameters, then signals (any, when signals is None)."""
    tree = _parse(text, "expr_start", "")
    builder = _Builder(text, "", params or {}, signals)
    return builder.build(tree.children[0], {})


def parse_spec(text: str, params: dict[str, float] | None = None, origin: str = "") -> Spec:
    """A spec file: ``param``, ``signal``, ``def`` and ``export`` items, built with the given
    parameter overrides (each must name a declared parameter)."""
    tree = _parse(text, "start", origin)
    overrides = dict(params or {})
    declared_signals: list[str] = []
    builder = _Builder(text, origin, {}, set())
    exports: dict[str, A.Node] = {}
    for item in tree.children:
        ch = item.children
        match item.data:
            case "param_decl":
                name = str(ch[0])
                if name in builder.params:
                    raise builder.error(ch[0], f"parameter '{name}' is declared twice")
                value = (
                    overrides.pop(name) if name in overrides else builder.constant(ch[1], {}, "a parameter")
                )
                builder.params[name] = float(value)
            case "signal_decl":
                declared_signals += [str(c) for c in ch]
                builder.signals = set(declared_signals)
            case "def_decl":
                name = str(ch[0])
                if name in builder.defs or name in BUILTINS:
                    raise builder.error(ch[0], f"definition '{name}' is declared twice or is a builtin")
                names = tuple(str(c) for c in ch[1].children if c is not None) if ch[1] else ()
                builder.defs[name] = _Def(names, ch[2])
            case "export_decl":
                name = str(ch[0])
                if name in exports:
                    raise builder.error(ch[0], f"'{name}' is exported twice")
                body = ch[1] if ch[1] is not None else Tree("name", [ch[0]], ch[0] and item.meta)
                node = builder.build(body, {})
                if isinstance(node, _Aggregator):
                    raise builder.error(body, "an export must be a term or a formula")
                exports[name] = node
    if overrides:
        raise SpecError(
            f"{origin + ': ' if origin else ''}unknown parameter(s) {', '.join(sorted(overrides))}; "
            f"the spec declares {', '.join(builder.params) or 'none'}"
        )
    if not exports:
        raise SpecError(f"{origin + ': ' if origin else ''}the spec exports nothing")
    return Spec(builder.params, tuple(declared_signals), exports, text, builder.defs)


def load_spec(path: str | Path, params: dict[str, float] | None = None) -> Spec:
    path = Path(path)
    return parse_spec(path.read_text(), params, origin=str(path))
