"""The package as editors and help() see it: stubs that match the module, docstrings."""

import ast
import inspect
import pydoc
from pathlib import Path

import psi
import psi._psi


def stub_docs():
    """(qualified name, docstring) of every documented definition of `_psi.pyi`."""
    tree = ast.parse((Path(psi.__file__).parent / "_psi.pyi").read_text())
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            yield node.name, ast.get_docstring(node)
            if isinstance(node, ast.ClassDef):
                for member in node.body:
                    if isinstance(member, ast.FunctionDef):
                        yield f"{node.name}.{member.name}", ast.get_docstring(member)


def test_the_stubs_document_what_the_module_has():
    documented = dict(stub_docs())
    for name, doc in documented.items():
        obj = psi._psi
        for part in name.split("."):
            obj = getattr(obj, part)
        if name.endswith("__init__"):
            continue
        assert doc is not None, name
        # The same words; lines may break elsewhere.
        assert " ".join(inspect.getdoc(obj).split()) == " ".join(doc.split()), name
    public = {n for n in dir(psi._psi) if not n.startswith("_")} | {"__version__"}
    assert public <= set(documented) | {"__version__"}, public - set(documented)
    for cls in (psi.Mesh, psi.Interpolator):
        members = {n for n in vars(cls) if not n.startswith("_")}
        assert members <= {n.split(".")[1] for n in documented if n.startswith(cls.__name__ + ".")}


def test_the_package_exports_and_the_type_marker():
    assert set(psi.__all__) == {
        "InputError", "Interpolator", "Mesh", "SolverError", "__version__",
        "check", "read_mesh", "run", "shapes", "write_mesh",
    }
    assert (Path(psi.__file__).parent / "py.typed").exists()
    assert psi.InputError.__module__ == "psi" and psi.Interpolator.__module__ == "psi"


def test_help_reads_well():
    text = pydoc.render_doc(psi.Interpolator, renderer=pydoc.plaintext)
    assert "Interpolator(models, faces=None, *, domain=0, method='poisson'" in text
    for method in ("frame(", "frames(", "blend(", "blend_many("):
        assert method in text
    assert "frames(self, /, ts, h=None, *, threads=None)" in text
    assert "Poisson Shape Interpolation" in pydoc.render_doc(psi, renderer=pydoc.plaintext)
