"""The Python code an FMU carries (``resources/python/``) and the FMU's GUID.

The bundled packages' imports of each other are made relative, so that the C layer
can import the bundle under a package name unique to the build (never through
``sys.path``; builds and FMUs never clash). The GUID is a hash of everything the
FMU carries: its model description, its Python code and the C layer's sources (not the
bytecode of that code, :mod:`fmubuild.bytecode`, which is derived from it and checked
against it at every import).
"""
import ast
import hashlib

from .compile import layer_digest
from .model_description import model_description
from .specs import BuildError

__all__ = ["bundle_files", "guid"]


def _relative_imports(source, depth, bundled, where):
    """``source`` with every ``from <bundled package>... import`` made relative
    (``depth`` = folders below the bundle root). ``import <bundled>`` is refused:
    it has no relative form."""
    tree = ast.parse(source)
    lines = source.splitlines(keepends=True)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in bundled:
                    raise BuildError(f"{where}:{node.lineno}: 'import {alias.name}' of a bundled "
                                     f"package: write 'from {alias.name.split('.')[0]} import ...'")
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] in bundled:
            i = node.lineno - 1
            old = f"from {node.module}"
            if old not in lines[i]:
                raise BuildError(f"{where}:{node.lineno}: cannot rewrite the import of {node.module}")
            lines[i] = lines[i].replace(old, "from " + "." * (depth + 1) + node.module, 1)
    out = "".join(lines)
    for node in ast.walk(ast.parse(out)):   # nothing absolute to a bundled package is left
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module \
                and node.module.split(".")[0] in bundled:
            raise BuildError(f"{where}: import of {node.module} left absolute")
    return out


def bundle_files(spec):
    """``{path in the FMU: bytes}`` of ``resources/python/``."""
    bundled = {p.name for p in spec.packages} | {spec.script.stem}
    files = {}
    for pkg in spec.packages:
        for path in sorted(pkg.rglob("*.py")):
            rel = path.relative_to(pkg.parent)
            text = _relative_imports(path.read_text(encoding="utf-8"), len(rel.parts) - 1,
                                     bundled, rel)
            files[f"resources/python/{rel.as_posix()}"] = text.encode()
    files[f"resources/python/{spec.script.name}"] = _relative_imports(
        spec.script.read_text(encoding="utf-8"), 0, bundled, spec.script.name).encode()
    files["resources/python/__init__.py"] = (
        f'"""Python code of {spec.name}.fmu, imported by the FMU\'s C layer under a package\n'
        f'name unique to this build (see fmu_src/runtime/ of the project)."""\n'
        f"from .{spec.script.stem} import create_slave  # noqa: F401\n").encode()
    return files




def guid(spec, deps, files, fmi=2):
    """The GUID (FMI 2.0) or instantiation token (FMI 3.0): a hash of the model
    description, the Python code and the C layer's sources."""
    h = hashlib.sha256()
    h.update(model_description(spec, deps, "{}", fmi))
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name])
    h.update(layer_digest().encode())
    d = h.hexdigest()
    return f"{{{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}}}"


