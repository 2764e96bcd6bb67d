"""What a result was computed with: Python, the platform, every runtime package, the models.

``summary.json`` and every report page carry :func:`environment`, so a report says exactly
what reproduces it: the versions of Wingman's runtime dependencies (and theirs, recursively),
the interpreter and platform, and the SHA-256 of every JSBSim file an aircraft is built from
(the model, the engines, propellers and systems it names, and Wingman's inner-loop system):
the models ship inside the ``jsbsim`` wheel and change with it. ``constraints.txt`` at the top
of the source tree pins the tested versions; ``make`` installs with it.
"""

from __future__ import annotations

import hashlib
import platform
import re
import sys
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

from packaging.requirements import Requirement

FILE_REF = re.compile(r'\bfile\s*=\s*"([^"]+)"')


def runtime_packages(root: str = "wingman") -> dict[str, str]:
    """Every installed runtime dependency of ``root``, recursively: ``{name: version}``.

    Optional extras (``[dev]``) are not followed; a requirement whose marker is false on
    this interpreter, or that is not installed, is left out.
    """
    seen: dict[str, str] = {}
    todo = [root]
    while todo:
        name = todo.pop()
        try:
            dist = distribution(name)
        except PackageNotFoundError:
            continue
        key = dist.metadata["Name"].lower()
        if key in seen:
            continue
        seen[key] = dist.version
        for text in dist.requires or []:
            req = Requirement(text)
            if req.marker is None or req.marker.evaluate({"extra": ""}):
                todo.append(req.name)
    seen.pop(root, None)
    return dict(sorted(seen.items()))


def model_files(model: str) -> list[Path]:
    """The JSBSim files an aircraft model is built from: the model and the files it names.

    Each ``file="NAME"`` of the model XML is looked up where JSBSim looks: the model's
    ``Engines`` and ``Systems`` folders, then the root's ``engine`` and ``systems`` folders. The
    model is this project's (``aircraft/models/NAME``) where it has one, else the wheel's.
    """
    import jsbsim
    from wingman.aircraft.adapter import model_folder

    root = Path(jsbsim.get_default_root_dir())
    folder = model_folder(model, root)
    main = folder / f"{model}.xml"
    files = [main]
    for name in sorted(set(FILE_REF.findall(main.read_text(errors="replace")))):
        for where in (folder / "Engines", folder / "Systems", root / "engine", root / "systems"):
            path = where / f"{name}.xml"
            if path.is_file():
                files.append(path)
                break
    return files


def file_hashes(paths: list[Path], base: Path | None = None) -> dict[str, str]:
    """SHA-256 of each file, keyed by its path relative to ``base`` (or its name).

    A file of a model this project writes (outside ``base``) is keyed ``models/NAME/...``.
    """
    from wingman.aircraft.adapter import MODELS_DIR

    out = {}
    for p in paths:
        if base is None:
            key = p.name
        elif p.is_relative_to(base):
            key = str(p.relative_to(base))
        else:
            key = str(p.relative_to(MODELS_DIR.parent))
        out[key] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def environment(models: list[str] = ()) -> dict:
    """Python, platform, runtime packages, and the hashes of the named JSBSim models' files.

    Parameters
    ----------
    models : list of str
        JSBSim model names (an aircraft file's ``model``) whose files to hash.
    """
    import jsbsim
    from wingman.aircraft.adapter import INNER_LOOPS_XML

    root = Path(jsbsim.get_default_root_dir())
    return {
        "python": sys.version.split()[0],
        "implementation": platform.python_implementation(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "packages": runtime_packages(),
        "models": {m: file_hashes(model_files(m), root) for m in sorted(set(models))},
        "inner_loops_sha256": hashlib.sha256(INNER_LOOPS_XML.read_bytes()).hexdigest(),
    }
