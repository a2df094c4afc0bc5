"""Runtime docstrings: every public name of springbench (and every public method and
property of its classes) has a real ``__doc__`` (what ``help()`` and Jupyter's ``?``
show), and it is the stub's docstring for that name, so the two cannot drift apart."""

import ast
import inspect
import pathlib

import pytest

import springbench as sb

STUB = pathlib.Path(__file__).resolve().parents[2] / "crates/py/python/springbench/_core.pyi"


def _stub_docs():
    """{"name": docstring, "Class.member": docstring} from the stub, None where a
    definition has no docstring."""
    tree = ast.parse(STUB.read_text())
    docs = {}
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            docs[node.name] = ast.get_docstring(node)
        if isinstance(node, ast.ClassDef):
            for member in node.body:
                if isinstance(member, ast.FunctionDef):
                    docs[f"{node.name}.{member.name}"] = ast.get_docstring(member)
    return docs


STUB_DOCS = _stub_docs()


def _normal(text):
    return " ".join(text.split())


def _public_objects():
    """(qualified name, object) of every public function, class, method and property."""
    found = []
    for name in sb.__all__:
        obj = getattr(sb, name)
        if not (inspect.isclass(obj) or callable(obj)):
            continue  # __version__: a str, documented by the package
        found.append((name, obj))
        if inspect.isclass(obj):
            # Only what the class itself defines: an exception's inherited `args` or
            # `with_traceback` are Python's, not ours.
            for member in sorted(vars(obj)):
                if not member.startswith("_"):
                    found.append((f"{name}.{member}", getattr(obj, member)))
    return found


PUBLIC = _public_objects()


def test_the_public_api_is_all_there():
    names = {n for n, _ in PUBLIC}
    assert {"run", "sweep", "equilibrium", "methods", "Scene.rope", "Scene.positions", "Simulation.step",
            "Simulation.set_state", "RunResult.time_to_rest_s", "RunResult.summary", "SceneError"} <= names


@pytest.mark.parametrize("name, obj", PUBLIC, ids=[n for n, _ in PUBLIC])
def test_docstring_is_the_stubs(name, obj):
    doc = obj.__doc__
    assert doc and len(doc.split()) >= 2, f"{name} has no docstring at runtime"
    if inspect.isfunction(obj) and name not in STUB_DOCS:
        # A function written in Python (e.g. springbench.suite): its docstring is its
        # source's, with no copy in the stub to drift from.
        return
    assert name in STUB_DOCS, f"{name} is not in the stub"
    stub = STUB_DOCS[name]
    assert stub, f"{name} has no docstring in the stub"
    assert _normal(doc) == _normal(stub), f"{name}: runtime and stub docstrings differ"


@pytest.mark.parametrize("name", ["run", "sweep", "Scene.rope", "Simulation.step"])
def test_help_shows_the_parameters(name):
    obj = sb
    for part in name.split("."):
        obj = getattr(obj, part)
    stub = ast.parse(STUB.read_text())
    # The parameter names of the stub's definition appear in the runtime signature.
    signature = inspect.signature(obj)
    for node in ast.walk(stub):
        if isinstance(node, ast.FunctionDef) and node.name == name.split(".")[-1]:
            expected = [a.arg for a in node.args.args if a.arg not in ("self", "cls")]
            break
    assert [p for p in signature.parameters if p != "self"][: len(expected)] == expected


@pytest.mark.parametrize("cls, first", [(sb.Scene, "positions"), (sb.Simulation, "scene")])
def test_constructors_show_their_parameters(cls, first):
    assert next(iter(inspect.signature(cls).parameters)) == first
