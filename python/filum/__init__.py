"""filum from Python: fiber scattering functions (BCSDFs) on NumPy arrays, and every stage of
the pipeline (simulate, analyse, compress, recolour, render) as a function.

Five lines::

    import filum, numpy as np
    report = filum.tabulate(model="chiang", res=10, output="t.filum")   # the CLI's --json report
    b = filum.load("t.filum")                                            # table, model, fiber...
    wi = np.array([[0.8, 0.0, 0.6]]); wo, weight, pdf = b.sample(wi, np.random.rand(1, 3))
    print(b.eval(wi, wo), b.albedo(wi), filum.check("t.filum")["reciprocity_nrmse"])

Every command of the ``filum`` binary is a function of the same name (``filum.fit``,
``filum.sh``, ``filum.dos.study``, ``filum.render``, ...): positional arguments are the
command's, options are keyword arguments (``theta_i=60`` for ``--theta-i 60``, ``log=True``
for ``--log``), and the result is the JSON report the command prints with ``--json``, as a
dict. ``help(filum.fit)`` shows the command's own help. The work runs in Rust, in this
process, on all cores; Ctrl-C stops it cleanly.

Directions are rows of unit vectors in the fiber frame: the fiber axis is +z, ``wi`` points
towards the light and ``wo`` towards the viewer (docs/conventions.md of the repository).
"""

import json as _json
import os as _os
from typing import Any, Dict, List

from . import errors
from ._filum import Bcsdf
from ._filum import help as _help
from ._filum import options as _options
from ._filum import run as _run
from ._filum import subcommands as _subcommands
from ._filum import version as _version
from .errors import Error, FileError, InputError

__version__ = _version()

__all__ = ["Bcsdf", "Error", "FileError", "InputError", "cli", "errors", "load", "read_table"]


def load(path, sampler: str = "cdf") -> Bcsdf:
    """Opens a BCSDF: a table, a Gaussian-mixture model, an analytic fiber TOML or a family
    folder written by ``filum dos family``, told apart by content as the command line does.
    ``sampler`` ("cdf" or "alias") is how a table draws its samples."""
    from ._filum import load as _load

    return _load(_os.fspath(path), sampler)


def read_table(path):
    """A table file's values as a NumPy array of shape (n_theta, n_phi, n_theta, n_phi,
    channels), float32, and its metadata as a dict. (``numpy.load`` reads the values too:
    the file is an .npy array followed by its metadata.)"""
    b = load(path)
    return b.values(), b.meta


def cli(*args) -> Dict[str, Any]:
    """Runs ``filum ARGS... --json`` in this process and returns its report as a dict:
    ``filum.cli("check", "t.filum")``."""
    return _json.loads(_run([_arg(a) for a in args]))


def _arg(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (str, bytes, _os.PathLike)):
        return _os.fsdecode(_os.fspath(v)) if not isinstance(v, str) else v
    return str(v)


class _Command:
    """One ``filum`` command as a callable; nested commands are its attributes."""

    def __init__(self, path: List[str]):
        self._path = path
        self._args = None
        self.__name__ = path[-1]
        self.__qualname__ = ".".join(path)
        self.__doc__ = _help(path)
        for sub in _subcommands(path) or []:
            setattr(self, sub.replace("-", "_"), _Command(path + [sub]))

    def _arguments(self):
        if self._args is None:
            self._args = _options(self._path)
        return self._args

    def __call__(self, *args, **kwargs) -> Dict[str, Any]:
        return _json.loads(_run(self.command_line(*args, **kwargs)))

    def command_line(self, *args, **kwargs) -> List[str]:
        """The arguments (after ``filum``) this call runs, for logs and for the shell."""
        spec = self._arguments()
        positional = [o for o in spec if o[1] == ""]
        # --json is always on: the report is what the function returns.
        named = {o[0]: o for o in spec if o[1] not in ("", "--json")}
        name = "filum." + ".".join(self._path)
        values = list(args)
        for p in positional[len(values):]:
            if p[0] in kwargs:
                values.append(kwargs.pop(p[0]))
        if len(values) > len(positional) and not (positional and positional[-1][3]):
            raise TypeError(
                f"{name}() takes {len(positional)} positional argument(s) "
                f"({', '.join(p[0] for p in positional) or 'none'}) but {len(values)} were given"
            )
        argv = list(self._path)
        for v in values:
            argv.extend(_arg(x) for x in (v if isinstance(v, (list, tuple)) else [v]))
        for key, v in kwargs.items():
            if key not in named:
                raise TypeError(
                    f"{name}() got an unexpected keyword argument {key!r}; its options are "
                    f"{', '.join(sorted(named))}"
                )
            _, flag, takes_value, repeated = named[key]
            if v is None or v is False and not takes_value:
                continue
            if not takes_value:
                if v is not True:
                    raise TypeError(f"{name}(): {key} is a switch: give True or False, not {v!r}")
                argv.append(flag)
            elif isinstance(v, (list, tuple)) and repeated:
                for x in v:
                    argv.extend([flag, _arg(x)])
            elif isinstance(v, (list, tuple)):
                argv.extend([flag, ",".join(_arg(x) for x in v)])
            else:
                argv.extend([flag, _arg(v)])
        return argv

    def __repr__(self) -> str:
        return f"<filum command {' '.join(self._path)!r}>"


for _name in _subcommands([]) or []:
    globals()[_name.replace("-", "_")] = _Command([_name])
    __all__.append(_name.replace("-", "_"))
del _name
