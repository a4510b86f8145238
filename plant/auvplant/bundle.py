"""Guard against running another copy of a bundled package.

In a Python host all FMUs share one interpreter and one ``sys.modules``. If a
package of the same name was imported first from elsewhere (another FMU of an
older build, or a source tree), this FMU would silently run that code.
:func:`check_bundled` compares the imported package with the copy in the
FMU's ``resources`` folder and reports any difference.
"""
import hashlib
import os
import sys

__all__ = ["check_bundled", "package_digest"]


def package_digest(folder):
    """SHA-256 over the names and bytes of the ``.py`` files of ``folder``."""
    h = hashlib.sha256()
    for name in sorted(os.listdir(folder)):
        if name.endswith(".py"):
            h.update(name.encode())
            with open(os.path.join(folder, name), "rb") as f:
                h.update(f.read())
    return h.hexdigest()


def check_bundled(resources, packages):
    """Return problems (empty list if none) for ``packages`` already imported
    from a different, non-identical copy than ``resources/<package>``."""
    problems = []
    if not resources:
        return problems
    for pkg in packages:
        mod = sys.modules.get(pkg)
        bundled = os.path.join(resources, pkg)
        if mod is None or not os.path.isdir(bundled):
            continue
        loaded = os.path.dirname(os.path.abspath(mod.__file__))
        if os.path.abspath(bundled) == loaded:
            continue
        if package_digest(loaded) != package_digest(bundled):
            problems.append(f"package '{pkg}' was already imported from {loaded}, which differs "
                            f"from the copy bundled in this FMU ({bundled}); refusing to run "
                            f"foreign code (load FMUs of one build in one process)")
    return problems
