"""One YAML loader for every file we read: configurations, the catalogue, sidecars.

YAML files are untrusted input. :func:`load_yaml_file` reads one with PyYAML's
safe loader (plain data only: no tags that build Python objects) and adds the
limits a data file should have:

* **bounded aliases** (``*name``): a "billion laughs" document of nested
  aliases is a few lines that expand into gigabytes as soon as anything walks
  it; a document whose aliases expand to more than :data:`MAX_NODES` values,
  or nest deeper than :data:`MAX_DEPTH`, or refer to themselves, is refused
  (``yaml.safe_dump`` writes aliases for shared lists, so they are allowed);
* **no duplicate keys** in a mapping (PyYAML silently keeps the last one);
* a **size limit** (:data:`MAX_BYTES`) and a nesting-depth limit;
* only a **regular file** is opened (a FIFO would block forever, a folder or a
  device is refused with one line): the file is read by
  :func:`modular_pkm.io.inputs.read_text`, the one reader of every input.

Every problem is a ``kind`` error (a :class:`~modular_pkm.support.errors.UserError`
subclass) whose one-line message names the file and, where PyYAML knows it,
the line.

PyYAML ships no type information (to mypy its classes are ``Any``), so the loader
classes below subclass ``Any`` and call methods mypy cannot see: those lines carry
``type: ignore`` comments that say so.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import yaml

from modular_pkm.io.inputs import read_text
from modular_pkm.support.errors import UserError, one_line
from modular_pkm.support.paths import StrPath

#: Largest YAML file we read (bytes). Our configurations are a few kB.
MAX_BYTES = 1_000_000
#: Deepest nesting of lists/mappings accepted, aliases expanded (our files use 4 or 5 levels).
MAX_DEPTH = 50
#: Most values (scalars, lists, mappings) a document may hold with its aliases expanded.
MAX_NODES = 100_000


class _Refused(yaml.YAMLError):  # type: ignore[misc]  # PyYAML's classes are Any to mypy
    """A YAML construct we refuse; ``problem`` says which and where."""

    def __init__(self, problem: str, mark: Any = None):
        super().__init__(problem)
        self.problem = problem
        self.problem_mark = mark


class _Limits:
    """The limits, on top of a PyYAML loader: bounded aliases, no duplicate keys, a depth limit."""

    _depth = 0
    _nodes = 0          # nodes composed, and aliases met, in this document
    _aliases = 0
    # Our own copy of the safe constructors (plain data only): xacro.load_yaml adds its unit tags
    # (!radians "<python expression>", ...) to yaml.SafeLoader itself, once per process, so a
    # loader that inherited SafeLoader's table would evaluate them after any xacro expansion.
    yaml_constructors = dict(yaml.constructor.SafeConstructor.yaml_constructors)
    yaml_multi_constructors = dict(yaml.constructor.SafeConstructor.yaml_multi_constructors)

    if TYPE_CHECKING:    # what the PyYAML loader this is mixed into provides
        def peek_event(self) -> Any: ...
        def check_event(self, *choices: Any) -> bool: ...
        def construct_object(self, node: Any, deep: bool = False) -> Any: ...

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Refused(f"nested deeper than {MAX_DEPTH} levels", self.peek_event().start_mark)
            if self.check_event(yaml.AliasEvent):
                self._aliases += 1
            else:
                self._nodes += 1
            return super().compose_node(parent, index)  # type: ignore[misc]  # the PyYAML loader's
        finally:
            self._depth -= 1

    def compose_document(self) -> Any:
        self._nodes = self._aliases = 0
        node = super().compose_document()  # type: ignore[misc]  # the PyYAML loader's
        if self._aliases or self._nodes > MAX_NODES:
            _check_expansion(node)      # without aliases the nodes are a tree, its depth checked above
        return node

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:  # an unhashable key: let PyYAML say so
                break
            if duplicate:
                raise _Refused(f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)  # type: ignore[misc]  # the PyYAML loader's


class DataLoader(_Limits, yaml.SafeLoader):  # type: ignore[misc]  # PyYAML's classes are Any to mypy
    """:class:`yaml.SafeLoader` with bounded aliases, no duplicate keys and a depth limit
    (PyYAML's pure-Python scanner and parser)."""


try:
    from yaml._yaml import CParser
except ImportError:          # PyYAML built without libyaml: DataLoader is the only loader
    CParser = None

if CParser is not None:
    class FastDataLoader(_Limits, yaml.composer.Composer, CParser,  # type: ignore[misc]  # PyYAML's classes are Any
                         yaml.constructor.SafeConstructor, yaml.resolver.Resolver):  # type: ignore[misc]
        """:class:`DataLoader` on libyaml's scanner and parser: a tenth of the time (the
        catalogue took 26 ms in pure Python, longer than a calibration). Only the events
        come from C; the composer (nodes, aliases, the depth limit), the constructor (plain
        data, duplicate keys) and the resolver are PyYAML's Python ones, as in DataLoader."""

        def __init__(self, stream: str) -> None:
            CParser.__init__(self, stream)
            yaml.composer.Composer.__init__(self)
            yaml.constructor.SafeConstructor.__init__(self)
            yaml.resolver.Resolver.__init__(self)

#: The loader :func:`load_yaml_text` uses.
LOADER = FastDataLoader if CParser is not None else DataLoader


def _check_expansion(root: Any) -> None:
    """Refuse a node graph whose aliases expand to more than MAX_NODES values, nest
    deeper than MAX_DEPTH or loop (iterative: an alias chain must not exhaust the stack)."""
    if root is None:
        return
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    open_: set[int] = set()
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        children = _children(node)
        if done:
            open_.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in children)
            depth[key] = 1 + max((depth[id(c)] for c in children), default=0)
            if size[key] > MAX_NODES:
                raise _Refused(f"its aliases expand to more than {MAX_NODES} values "
                               "(a 'billion laughs' document?)", node.start_mark)
            if depth[key] > MAX_DEPTH:
                raise _Refused(f"nested deeper than {MAX_DEPTH} levels (aliases expanded)", node.start_mark)
            continue
        if key in size:
            continue
        if key in open_:
            raise _Refused("an alias refers to the list or mapping that contains it", node.start_mark)
        open_.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in size)


def _children(node: Any) -> list[Any]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [x for pair in node.value for x in pair]
    return []


def load_yaml_text(text: str, label: object, kind: type[UserError] = UserError) -> Any:
    """Parse YAML ``text`` (from ``label``, for messages) with :data:`LOADER` (:class:`DataLoader`'s
    limits, on libyaml's parser when PyYAML has it).

    >>> load_yaml_text("legs: [leg1, leg2]", "robot.yaml")
    {'legs': ['leg1', 'leg2']}
    >>> load_yaml_text("a: 1\\na: 2", "robot.yaml")
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: robot.yaml: duplicate key 'a' at line 2
    >>> load_yaml_text("a: &x [1, *x]", "robot.yaml")
    Traceback (most recent call last):
    modular_pkm.support.errors.UserError: robot.yaml: an alias refers to the list or mapping that contains it at line 1
    """
    if len(text) > MAX_BYTES:
        raise kind.at(label, f"larger than {MAX_BYTES} bytes")
    try:
        return yaml.load(text, Loader=LOADER)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}" if mark is not None else ""
        if isinstance(exc, _Refused):
            what = exc.problem
        elif isinstance(exc, yaml.constructor.ConstructorError) and "tag" in str(exc.problem):
            what = "YAML tags that build objects (!!python/...) are not accepted"
        elif text.lstrip("\ufeff \t\r\n").startswith("<"):     # a URDF or xacro given as a YAML file
            what, at = "is XML (a URDF?), not YAML", ""
        else:      # PyYAML's own problem text ('mapping values are not allowed here') helps find the typo
            problem = getattr(exc, "problem", None)
            at += f": {one_line(problem)}" if problem else ""
            what = "not valid YAML"
        raise kind.at(label, f"{what}{at}") from None
    except RecursionError:
        raise kind.at(label, f"nested deeper than {MAX_DEPTH} levels") from None
    except UnicodeEncodeError:     # a lone surrogate: libyaml takes the text as UTF-8
        raise kind.at(label, "not valid YAML") from None


def load_yaml_file(path: StrPath, kind: type[UserError] = UserError) -> Any:
    """Read and parse the YAML file ``path`` (see the module docstring for what is refused)."""
    return load_yaml_text(read_text(path, kind, limit=MAX_BYTES), path, kind)


def dump_yaml(data: Any, **options: Any) -> str:
    """``yaml.safe_dump(data, **options)``: the same text, from libyaml's emitter when PyYAML
    has it (a sidecar in 0.6 ms instead of 2.5 ms).

    >>> dump_yaml({"home": {"xyz": [0.0, 0.0, 0.39]}}, default_flow_style=None)
    'home:\\n  xyz: [0.0, 0.0, 0.39]\\n'
    """
    return str(yaml.dump(data, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), **options))
