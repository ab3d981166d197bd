"""Type stubs of the filum package (see filum/__init__.py)."""

from os import PathLike
from typing import Any, Dict, List, Tuple, Union

import numpy as np
import numpy.typing as npt

from . import errors as errors
from ._filum import Bcsdf as Bcsdf
from .errors import Error as Error, FileError as FileError, InputError as InputError

__version__: str
_Arg = Union[str, PathLike[str], int, float]
_Report = Dict[str, Any]

def load(path: Union[str, PathLike[str]], sampler: str = "cdf") -> Bcsdf: ...
def read_table(path: Union[str, PathLike[str]]) -> Tuple[npt.NDArray[np.float32], Dict[str, Any]]: ...
def cli(*args: _Arg) -> _Report: ...

class _Command:
    """A `filum` command: positional arguments are the command's, keyword arguments its
    options (`theta_i=60` for `--theta-i 60`, `log=True` for `--log`); returns the JSON
    report it prints with `--json`, as a dict. Nested commands are attributes."""
    def __call__(self, *args: Any, **options: Any) -> _Report: ...
    def command_line(self, *args: Any, **options: Any) -> List[str]: ...
    def __getattr__(self, name: str) -> "_Command": ...

simulate: _Command
merge: _Command
fibers: _Command
tabulate: _Command
info: _Command
check: _Command
slice: _Command
fit: _Command
compare: _Command
export: _Command
sh: _Command
eval: _Command
sample: _Command
bench: _Command
render: _Command
scenes: _Command
dos: _Command
dataset: _Command
demo: _Command
report: _Command
