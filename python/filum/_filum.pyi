"""Type stubs of filum's native module (crates/python/src/lib.rs)."""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Rows = Union[npt.ArrayLike, Sequence[Sequence[float]]]
_F64 = npt.NDArray[np.float64]

class Bcsdf:
    """A fiber's scattering function (table, mixture model, analytic fiber, family): rows of
    unit directions in the fiber frame (axis +z, wi towards the light, wo towards the
    viewer), float32 or float64, shape (N, 3)."""

    def eval(self, wi: _Rows, wo: _Rows) -> _F64:
        """f(wi, wo) in 1/sr per channel, shape (N, 3)."""
    def pdf(self, wi: _Rows, wo: _Rows) -> _F64:
        """The density (1/sr) with which `sample` draws wo, shape (N,)."""
    def eval_pdf(self, wi: _Rows, wo: _Rows) -> Tuple[_F64, _F64]:
        """`eval` and `pdf` in one call."""
    def sample(self, wi: _Rows, u: _Rows) -> Tuple[_F64, _F64, _F64]:
        """wo (N, 3), weight = f / pdf (N, 3), pdf (N,) from uniform numbers u in [0, 1)."""
    def albedo(self, wi: _Rows) -> _F64:
        """The directional albedo per channel, shape (N, 3)."""
    def projected_width(self, phi: Sequence[float]) -> _F64:
        """The projected width along each azimuth (radians) relative to the diameter."""
    def values(self) -> npt.NDArray[np.float32]:
        """A table's values, shape (n_theta, n_phi, n_theta, n_phi, channels)."""
    @property
    def max_projected_width(self) -> float: ...
    @property
    def kind(self) -> str:
        """"table", "gmm", "analytic" or "gmm family"."""
    @property
    def path(self) -> str: ...
    @property
    def can_sample(self) -> bool: ...
    @property
    def nbytes(self) -> int: ...
    @property
    def meta(self) -> Optional[Dict[str, Any]]:
        """The metadata stored with a table or model; None for other kinds."""

def load(path: Union[str, PathLike[str]], sampler: str = "cdf") -> Bcsdf: ...
def run(args: List[str]) -> str: ...
def help(path: List[str]) -> Optional[str]: ...
def subcommands(path: List[str]) -> Optional[List[str]]: ...
def options(path: List[str]) -> Optional[List[Tuple[str, str, bool, bool]]]: ...
def version() -> str: ...
