"""The hand-written stub ``_native.pyi`` agrees with the native module: the same public names, the
same public members per class (properties as properties, static methods as static methods), the
same exception bases, and wherever the runtime exposes a signature (``__text_signature__``), the
same parameter names, order and defaults."""

import ast
import inspect
from pathlib import Path

import pytest

import nlgoals_rs._native as native

STUB = ast.parse((Path(native.__file__).parent / "_native.pyi").read_text())
#: Dunders that change how an object is used, so the stub must say whether a class has them.
PROTOCOL = {"__len__", "__getitem__", "__iter__", "__contains__"}


def public(name: str) -> bool:
    return not name.startswith("_") or name in PROTOCOL or name == "__version__"


def stub_names() -> dict[str, ast.stmt]:
    names: dict[str, ast.stmt] = {}
    for node in STUB.body:
        if isinstance(node, ast.ClassDef | ast.FunctionDef):
            names[node.name] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names[node.target.id] = node
        elif isinstance(node, ast.Assign):  # a type alias: public only if the module has it too
            names.update((t.id, node) for t in node.targets if isinstance(t, ast.Name))
    return {k: v for k, v in names.items() if public(k)}


def stub_members(cls: ast.ClassDef) -> dict[str, str]:
    """Public members of a stub class and their kind: property, staticmethod, method or attribute."""
    members: dict[str, str] = {}
    for node in cls.body:
        if isinstance(node, ast.FunctionDef):
            decorators = {d.id if isinstance(d, ast.Name) else d.attr for d in node.decorator_list}
            kind = "property" if "property" in decorators else "staticmethod" if "staticmethod" in decorators else None
            if "setter" not in decorators:
                members[node.name] = kind or "method"
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            members[node.target.id] = "attribute"
    return {k: v for k, v in members.items() if public(k)}


def runtime_members(cls: type) -> dict[str, str]:
    members = {}
    for name, value in vars(cls).items():
        if not public(name):
            continue
        if inspect.isgetsetdescriptor(value) or isinstance(value, property):
            members[name] = "property"
        elif isinstance(value, staticmethod):
            members[name] = "staticmethod"
        else:
            members[name] = "method"
    return members


def stub_parameters(fn: ast.FunctionDef, *, method: bool) -> list[tuple[str, object]]:
    """``(name, default)`` of each parameter (``inspect.Parameter.empty`` without one), ``self`` dropped."""
    args = fn.args
    positional = args.posonlyargs + args.args
    defaults = [inspect.Parameter.empty] * (len(positional) - len(args.defaults)) + [
        ast.literal_eval(d) for d in args.defaults
    ]
    params = list(zip((a.arg for a in positional), defaults, strict=True))
    params += [
        (a.arg, inspect.Parameter.empty if d is None else ast.literal_eval(d))
        for a, d in zip(args.kwonlyargs, args.kw_defaults, strict=True)
    ]
    return params[1:] if method else params


def runtime_parameters(obj: object) -> list[tuple[str, object]] | None:
    """The runtime's parameters, or None where it exposes no signature."""
    if getattr(obj, "__text_signature__", None) is None:
        return None
    params = list(inspect.signature(obj).parameters.values())
    return [(p.name, p.default) for p in params]


def same_parameters(stub: list[tuple[str, object]], runtime: list[tuple[str, object]]) -> bool:
    # A default the text signature cannot spell (a Rust expression) shows as `...`: only its presence counts.
    return [n for n, _ in stub] == [n for n, _ in runtime] and all(
        (s is inspect.Parameter.empty) == (r is inspect.Parameter.empty) and (r is Ellipsis or s == r)
        for (_, s), (_, r) in zip(stub, runtime, strict=True)
    )


def test_the_stub_names_every_public_name_of_the_module_and_no_other():
    runtime = {name for name in dir(native) if public(name)}
    assert set(stub_names()) == runtime


CLASSES = [n for n, node in stub_names().items() if isinstance(node, ast.ClassDef)]
FUNCTIONS = [n for n, node in stub_names().items() if isinstance(node, ast.FunctionDef)]


@pytest.mark.parametrize("name", CLASSES)
def test_every_class_has_the_stubs_members(name):
    node = stub_names()[name]
    cls = getattr(native, name)
    stub = stub_members(node)
    if issubclass(cls, BaseException):
        # An exception's attributes are set on each instance when it is raised, not on the class.
        assert [b.id for b in node.bases] == [b.__name__ for b in cls.__bases__]
        stub = {k: v for k, v in stub.items() if v != "attribute"}
    else:
        stub.pop("__init__", None)
    assert stub == runtime_members(cls)


@pytest.mark.parametrize("name", CLASSES)
def test_constructors_and_methods_take_the_stubs_parameters(name):
    node = stub_names()[name]
    cls = getattr(native, name)
    methods = {m.name: m for m in node.body if isinstance(m, ast.FunctionDef)}
    checked = {}
    if "__init__" in methods:
        checked["__init__"] = (stub_parameters(methods["__init__"], method=True), runtime_parameters(cls))
    for member, kind in stub_members(node).items():
        # Slot dunders take their arguments by position, under names of CPython's choosing.
        if kind in ("method", "staticmethod") and not member.startswith("__"):
            value = vars(cls)[member]
            runtime = runtime_parameters(value.__func__ if isinstance(value, staticmethod) else value)
            params = runtime and (runtime if kind == "staticmethod" else runtime[1:])
            checked[member] = (stub_parameters(methods[member], method=kind == "method"), params)
    wrong = {m: (s, r) for m, (s, r) in checked.items() if r is not None and not same_parameters(s, r)}
    assert not wrong


@pytest.mark.parametrize("name", FUNCTIONS)
def test_functions_take_the_stubs_parameters(name):
    runtime = runtime_parameters(getattr(native, name))
    assert runtime is not None, f"{name} exposes no signature"
    stub = stub_parameters(stub_names()[name], method=False)
    assert same_parameters(stub, runtime), (stub, runtime)
