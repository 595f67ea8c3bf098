"""Type stubs of the probs package (ProbS movement primitive libraries)."""

from os import PathLike
from typing import Any, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

DEFAULT_HEURISTICS: list[str]

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
Path = Union[str, "PathLike[str]"]

class Primitive:
    """A ProMP ``N(w | mu_k, Sigma_k)`` (Eq. 2); ``y(z) ~ N(Phi(z)^T mu, Phi(z)^T Sigma Phi(z) + Sigma_y)``."""

    @property
    def index(self) -> int: ...
    @property
    def weight(self) -> float: ...
    @property
    def duration(self) -> Optional[Tuple[float, float]]: ...
    @property
    def mean(self) -> FloatArray: ...
    @property
    def covariance(self) -> FloatArray: ...
    def mean_trajectory(self, n: int) -> FloatArray:
        """``Phi(z_t)^T mu_k`` at ``n`` phases, ``(n, D)`` in data units."""
    def var_trajectory(self, n: int) -> FloatArray:
        """diag ``Phi(z_t)^T Sigma_k Phi(z_t) + Sigma_y`` at ``n`` phases, ``(n, D)``."""

class Library:
    """A learned library: primitives, durations, transitions, and how to cut new data."""

    @staticmethod
    def load(path: Path) -> Library: ...
    def save(self, path: Path) -> None: ...
    def to_json(self) -> str: ...
    def __len__(self) -> int: ...
    @property
    def columns(self) -> list[str]: ...
    @property
    def dt(self) -> float: ...
    @property
    def heuristics(self) -> list[str]: ...
    @property
    def weights(self) -> FloatArray: ...
    @property
    def transitions(self) -> Optional[FloatArray]:
        """``(K+1, K+1)``; row and column ``K`` are START and END."""
    @property
    def durations(self) -> Optional[FloatArray]:
        """``(K, 2)``: ``mu_k, sigma_k`` of ``ln d`` (samples)."""
    @property
    def primitives(self) -> list[Primitive]: ...
    def primitive(self, k: int) -> Primitive: ...
    def predict(
        self, demos: Sequence[FloatArray], cuts: Optional[Sequence[Sequence[int]]] = None
    ) -> list[IntArray]:
        """Most probable labelled segmentations, ``(m_i, 3)``: start, end, primitive."""
    def log_likelihood(
        self, demos: Sequence[FloatArray], cuts: Optional[Sequence[Sequence[int]]] = None
    ) -> FloatArray:
        """``log Z`` of each demonstration under the library."""
    def recognize(self, stream: FloatArray, cuts: Optional[Sequence[int]] = None) -> FloatArray:
        """``(n, K)``: ``p(k running at t | y_0..y_t)``, forward messages only."""
    def sample(
        self,
        order: Sequence[int],
        n: Optional[int] = None,
        seed: int = 0,
        via: Optional[Sequence[Tuple[int, float, FloatArray]]] = None,
        mean: bool = False,
    ) -> FloatArray:
        """Executes ``order`` as one continuous trajectory, ``(n, D)`` in data units."""

class ProbS:
    """The ProbS estimator (Algorithm 1)."""

    heuristic: Optional[list[str]]
    verbose: bool
    params: dict[str, Any]
    library_: Library
    segmentations_: list[IntArray]
    objective_: float
    def __init__(
        self, heuristic: Union[None, str, Sequence[str]] = None, verbose: bool = False, **params: Any
    ) -> None: ...
    def get_params(self, deep: bool = True) -> dict[str, Any]: ...
    def fit(
        self,
        demos: Sequence[FloatArray],
        cuts: Optional[Sequence[Sequence[int]]] = None,
        dt: float = 1.0,
        initial: Optional[Sequence[IntArray]] = None,
    ) -> ProbS: ...
    def predict(
        self, demos: Sequence[FloatArray], cuts: Optional[Sequence[Sequence[int]]] = None
    ) -> list[IntArray]: ...
    def fit_predict(
        self,
        demos: Sequence[FloatArray],
        cuts: Optional[Sequence[Sequence[int]]] = None,
        dt: float = 1.0,
        initial: Optional[Sequence[IntArray]] = None,
    ) -> list[IntArray]: ...
