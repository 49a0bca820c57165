"""Laws from outside the package: found by import path ("package.module:Class") or by file
("path/to/file.py:Class"), built as the built-ins are (``cls(model, **gains)``), checked before
a run, and identified by their class and the source of their module (a study's run id changes
when the law does)."""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import re
import sys
from pathlib import Path

import numpy as np

from ...errors import ConfigurationError
from .base import Controller

#: a law in a file: "path/to/file.py:Class" (the path as the user gives it, from the working
#: folder)
FILE_LAW = re.compile(r"^(?P<file>.+\.py):(?P<attr>[A-Za-z_][\w.]*)$")
#: the module name a law's file is imported under (followed by 12 hex digits of its path)
FILE_MODULE = "crusher_pin_law_"


def _file_module(path: str, file: str):
    """The module of the Python file ``file`` (imported once a process, under a name made of
    its resolved path, so the same file is one module however it is spelt)."""
    f = Path(file).expanduser()
    if not f.is_file():
        raise ConfigurationError(f"controller {path!r}: no file {f}")
    name = FILE_MODULE + hashlib.sha256(str(f.resolve()).encode()).hexdigest()[:12]
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, f.resolve())
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 - the user's file: its own error, in one line
        del sys.modules[name]
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise ConfigurationError(f"controller {path!r}: importing {f} raised "
                                 f"{type(exc).__name__}: {first}") from None
    return module


def load_law(path: str) -> type:
    """The :class:`Controller` subclass at ``path`` ("module:Class" or "file.py:Class"), or a
    one-line :class:`ConfigurationError` naming what is missing."""
    match = FILE_LAW.match(path)
    if match:
        module_name, attr = match["file"], match["attr"]
        module = _file_module(path, module_name)
    else:
        module_name, _, attr = path.partition(":")
        try:
            module = importlib.import_module(module_name)
        except Exception as exc:  # noqa: BLE001 - any failure to import is the user's to see
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            hint = ("; it is a file: a law's file ends in .py" if Path(module_name).is_file()
                    else "")
            raise ConfigurationError(f"controller {path!r}: cannot import {module_name!r} "
                                     f"({type(exc).__name__}: {first}){hint}") from None
    obj = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ConfigurationError(f"controller {path!r}: {module_name!r} has no {attr!r}")
        obj = getattr(obj, part)
    if not (inspect.isclass(obj) and issubclass(obj, Controller)):
        raise ConfigurationError(f"controller {path!r} is not a crusher_pin.Controller subclass "
                                 f"(subclass it and implement task_force)")
    return obj


def law_path(cls: type) -> str:
    """The import path "module:Class" of a law class ("file.py:Class", the file's resolved
    path, for a law loaded from a file)."""
    module = sys.modules.get(cls.__module__)
    if cls.__module__.startswith(FILE_MODULE) and getattr(module, "__file__", None):
        return f"{module.__file__}:{cls.__qualname__}"
    return f"{cls.__module__}:{cls.__qualname__}"


def law_identity(path: str) -> dict:
    """{"law": the class's qualified name, "source": 16 hex digits of its module's source}:
    what a study's run id holds of a law from outside (a law that does not import: its path
    and no source, so the run is tried and fails with its own one-line message)."""
    try:
        cls = load_law(path)
        source = inspect.getsource(inspect.getmodule(cls))
    except (ConfigurationError, OSError, TypeError):
        return {"law": path, "source": None}
    return {"law": law_path(cls), "source": hashlib.sha256(source.encode()).hexdigest()[:16]}


def build_law(path: str, model, gains: dict) -> Controller:
    """``load_law(path)(model, **gains)``, a class that raises there named in one line."""
    cls = load_law(path)
    try:
        return cls(model, **gains)
    except Exception as exc:  # noqa: BLE001 - a user's constructor may raise anything
        raise ConfigurationError(f"controller {path!r}: {cls.__qualname__}(model, "
                                 f"**{gains!r}) raised {type(exc).__name__}: {exc}") from None


def check_law(law, X: np.ndarray, ref) -> None:
    """Refuse what is not a working law, in one line naming the object and what it lacks:
    not a :class:`Controller`, or forces at the start that are not six finite numbers."""
    what = f"{type(law).__module__}.{type(law).__qualname__}"
    if not isinstance(law, Controller):
        raise ConfigurationError(f"controller {law!r:.60} ({what}) is not a crusher_pin."
                                 f"Controller: subclass it and implement task_force(t, X, Xd, "
                                 f"ref) -> (F, J)")
    try:
        tau = np.asarray(law(0.0, np.asarray(X, float), np.zeros(6), ref), dtype=float)
    except ConfigurationError:
        raise
    except Exception as exc:  # noqa: BLE001 - the user's law, called once to check it
        raise ConfigurationError(f"controller {what}: calling it at the start raised "
                                 f"{type(exc).__name__}: {exc}") from None
    if tau.shape != (6,) or not np.all(np.isfinite(tau)):
        raise ConfigurationError(f"controller {what} must give six finite forces [N] at the "
                                 f"start, got {np.asarray(tau).tolist()!r:.120}")
