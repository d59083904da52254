"""Physical (SI) parameters and the dimensionless chain of the paper.

The paper's Eq. "Equação mecânica dim" is written per unit mass, so every physical parameter
here is mass-normalized: stiffnesses are divided by ``m`` (1/s^2 for the linear ones,
1/(s^2 m^2) = N/(kg m^3) for the cubic ones), the excitation is a base acceleration (m/s^2).
The scaling to Eq. "Eq mec normalizada" follows the Appendix table "parâmetros_lattice" and the
reading fixed in ``shared/docs/model-notes.md``:

* ``beta = eps * beta_eps``, ``zeta = eps * zeta_eps``, ``f(n) = eps * f_eps(n)``,
  ``C_l = eps * C_l_eps``, ``C_nl = eps**2 * C_nl_eps``;
* ``t = omega0 t_f``, ``u = sqrt(beta_eps) U / omega0``, ``mu = f_eps / omega0^2``,
  ``chi_l = C_l_eps / omega0^2``, ``chi_nl = C_nl_eps / beta_eps``,
  ``K = F sqrt(beta_eps) / omega0^3``, ``Theta = Omega / omega0``;
* ``Theta = (1 + eps sigma) / 3`` (Eq. "Theta") and ``Lambda = K / (2 (Theta^2 - 1))``
  (Eq. "Lambda").
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
from dataclasses import dataclass
from typing import Any, Iterable, Sequence

import numpy as np

from .errors import ParameterError as ParameterError  # re-exported: params.ParameterError is errors.ParameterError

BOUNDARIES = ("fixed", "free", "periodic")


def close_match(name: str, allowed: Iterable[str]) -> str:
    """A ' (did you mean ...?)' hint for a misspelled key, or ''."""
    hit = difflib.get_close_matches(name, list(allowed), n=1, cutoff=0.6)
    return f" (did you mean '{hit[0]}'?)" if hit else ""


#: Theta within this distance of 1 or 3 counts as the singularity itself: the amplitude
#: equations divide by Theta^2 - 1, Theta (Theta - 3) and Theta^2 - 9, and closer than this the
#: coefficients exceed a billion times their size at the superharmonic resonance Theta ~ 1/3.
THETA_SINGULARITY_TOL = 1e-9

#: The excitation frequencies at which the amplitude equations (Eqs. "soliton", "Lambda",
#: table "auxiliares_sen_coseno") are singular.
SINGULAR_THETAS = (1.0, 3.0)

#: The Theta the amplitude equations take: they describe the superharmonic resonance Theta ~ 1/3,
#: and far outside this range their coefficients (powers of Theta and of 1 / Theta) and a run's
#: periods 2 pi / Theta leave the floating-point range (Theta = 1e160 overflowed in Lambda, and
#: Theta = 1e-300 divided by zero in the integrator, both with a traceback).
AMPLITUDE_THETA_RANGE = (1e-6, 1e6)


def is_number(x: Any) -> bool:
    """A real number of Python or numpy (np.int64(100), np.float32(0.5)), not a bool; the one test
    of the options' validators (they refused numpy scalars where Python's were taken)."""
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


def is_count(x: Any, least: int) -> bool:
    """An integer of Python or numpy >= ``least``, not a bool."""
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_)) and bool(x >= least)


def _is_real(x: Any) -> bool:
    return is_number(x) and math.isfinite(x)


def check_amplitude_Theta(Theta: Any) -> None:
    """Raise ``ParameterError`` ("Theta") unless Theta > 0 avoids the amplitude singularities.

    Lambda and u1 divide by Theta^2 - 1, L1 by Theta (Theta - 3), L5 by Theta^2 - 9; the full
    lattice has none of these. This is the one check the amplitude equations, the kernels,
    continuation and the 1-DOF analysis use.

    Examples
    --------
    >>> check_amplitude_Theta(0.336)
    >>> check_amplitude_Theta(1.0)
    Traceback (most recent call last):
    ...
    duffing_lattice.errors.ParameterError: Theta: Theta = 1.0 is a singularity of the amplitude equations (Theta = 1 and 3 divide by zero); use the lattice model
    """
    if not _is_real(Theta) or Theta <= 0.0:
        raise ParameterError([("Theta", f"must be a finite number > 0, got {Theta!r}")])
    lo, hi = AMPLITUDE_THETA_RANGE
    if not lo <= Theta <= hi:
        raise ParameterError([("Theta", f"Theta = {Theta} is outside [{lo:g}, {hi:g}], where the amplitude "
                               "equations' coefficients stay in the floating-point range (they describe "
                               "Theta ~ 1/3); use the lattice model")])
    for s in SINGULAR_THETAS:
        if abs(Theta - s) < THETA_SINGULARITY_TOL:
            raise ParameterError([("Theta", f"Theta = {Theta} is a singularity of the amplitude "
                                   "equations (Theta = 1 and 3 divide by zero); use the lattice model")])


class _Problems:
    """Collects every invalid field so that one error reports them all.

    The field checks shared by :class:`Chain` and :class:`PhysicalParameters` live here, once.
    """

    def __init__(self) -> None:
        self.items: list[tuple[str, str]] = []

    def add(self, name: str, msg: str) -> None:
        self.items.append((name, msg))

    def raise_if_any(self) -> None:
        if self.items:
            raise ParameterError(self.items)

    def finite(self, name: str, value: Any) -> bool:
        arr = np.asarray(value, dtype=float)
        # the array methods: np.all's dispatch wrapper cost more than the test (a Monte Carlo
        # builds a chain per sample)
        if not np.isfinite(arr).all():
            self.add(name, f"must be finite, got {_show(value)}")
            return False
        return True

    def count(self, N: Any) -> int:
        """The number of sites, or 1 (a stand-in that lets the other checks run) when invalid."""
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
            self.add("N", f"must be an integer >= 1, got {N!r}")
            return 1
        return int(N)

    def damping(self, name: str, value: Any, N: int, B: int | None = None) -> np.ndarray | None:
        arr = _per_site(self, name, value, N, B)
        if arr is not None and (arr < 0).any():
            self.add(name, "damping ratio must be >= 0")
        return arr

    def sign(self, value: Any) -> int:
        if value not in (1, -1) or isinstance(value, bool):
            self.add("sign", f"must be +1 (hardening) or -1 (softening), got {value!r}")
            return 1
        return int(value)

    def eps(self, value: Any) -> float:
        if not _is_real(value) or not (0.0 < value < 1.0):
            self.add("eps", f"must satisfy 0 < eps < 1, got {value!r}")
            return 0.5
        return float(value)

    def positive(self, name: str, value: Any, unit: str = "") -> float:
        if not _is_real(value) or not (value > 0.0):
            self.add(name, f"must be a finite number > 0{unit}, got {value!r}")
            return 1.0
        return float(value)

    def boundary(self, value: Any) -> str:
        if value not in BOUNDARIES:
            self.add("boundary", f"must be one of {BOUNDARIES}, got {value!r}" + close_match(str(value), BOUNDARIES))
        return str(value)

    def couplings(self, lin_name: str, nl_name: str, lin: Any, nl: Any,
                  N: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """Linear and nonlinear couplings padded to one order alpha, which must be < N."""
        a = _orders(self, lin_name, lin)
        b = _orders(self, nl_name, nl)
        if a is None or b is None:
            return (), ()
        alpha = max(len(a), len(b))
        a = a + (0.0,) * (alpha - len(a))
        b = b + (0.0,) * (alpha - len(b))
        if alpha >= N and any(c != 0 for c in a + b):
            self.add(lin_name, f"coupling order alpha = {alpha} must be < N = {N}")
        return a, b


def _show(value: Any) -> str:
    arr = np.asarray(value)
    if arr.ndim == 0:
        return repr(value)
    if arr.size > 6:
        return f"array of length {arr.size}"
    return repr(arr.tolist())


def _per_site(problems: _Problems, name: str, value: Any, N: int, B: int | None = None) -> np.ndarray | None:
    """A per-site array of length N from a scalar or a sequence, read-only; with ``B``, the (B, N)
    rows of B chains (:meth:`Chain.replace_sites`)."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        problems.add(name, f"must be a number or a list of {N} numbers, got {_show(value)}")
        return None
    if B is not None:
        if arr.shape != (B, N):
            problems.add(name, f"must have shape (chains, N) = ({B}, {N}) as the other rows, got shape {arr.shape}")
            return None
    elif arr.ndim == 0:
        arr = np.full(N, float(arr))
    elif arr.ndim != 1 or arr.size != N:
        problems.add(name, f"must be a scalar or have length N = {N}, got shape {arr.shape}")
        return None
    arr = arr.copy()
    if not problems.finite(name, arr):
        return None
    arr.setflags(write=False)
    return arr


def _orders(problems: _Problems, name: str, value: Any) -> tuple[float, ...] | None:
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        problems.add(name, f"must be a list of numbers (one per coupling order), got {value!r}")
        return None
    if arr.ndim != 1:
        problems.add(name, f"must be a flat list (one value per coupling order), got shape {arr.shape}")
        return None
    if not problems.finite(name, arr):
        return None
    return tuple(arr.tolist())                  # Python floats (arr is float64)


def _value_key(obj: Any) -> tuple[Any, ...]:
    """The fields of a parameter dataclass as hashable values (arrays as tuples, exactly)."""
    return tuple(tuple(v.tolist()) if isinstance(v, np.ndarray) else v
                 for v in (getattr(obj, f.name) for f in dataclasses.fields(obj)))


def _same_values(a: Any, b: Any) -> bool:
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            if not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


@dataclass(frozen=True, eq=False)
class Chain:
    """The dimensionless lattice of Eq. "Eq mec normalizada", immutable and validated.

    Two chains are equal when every field is (arrays compared exactly); chains hash by value.

    Parameters
    ----------
    zeta_eps, mu, K : array_like, shape (N,) or scalar
        Damping ratio divided by ``eps``, disorder ``mu(n)`` and forcing amplitude ``K_n`` per site.
    chi_l, chi_nl : sequence of float, length alpha
        Linear and nonlinear coupling to the k-th neighbour, k = 1..alpha. ``chi_nl`` may be
        shorter than ``chi_l`` (missing orders are zero).
    sign : {+1, -1}
        +1 hardening, -1 softening (the paper's ``±``).
    eps : float
        Perturbation parameter, 0 < eps < 1.
    Theta : float
        Excitation frequency over omega0; superharmonic resonance near 1/3.
    boundary : {"fixed", "free", "periodic"}
        Chain ends: fixed (u = 0, A = 0 outside), free (no spring past the end) or periodic.
    N : int, optional
        Number of sites; inferred from the first per-site array when omitted (1 if all are scalars).

    Examples
    --------
    >>> c = Chain(zeta_eps=0.3, mu=[0.0, -5.0, 0.0], K=1.4, chi_l=(2.5,))
    >>> c.N, c.alpha, c.disordered_site
    (3, 1, 1)
    >>> c == Chain(zeta_eps=[0.3, 0.3, 0.3], mu=[0.0, -5.0, 0.0], K=1.4, chi_l=[2.5], chi_nl=[0.0])
    True
    """

    zeta_eps: np.ndarray
    mu: np.ndarray
    K: np.ndarray
    chi_l: tuple[float, ...]
    chi_nl: tuple[float, ...]
    sign: int
    eps: float
    Theta: float
    boundary: str
    N: int

    def __init__(self, zeta_eps: Any, mu: Any, K: Any, chi_l: Any = (), chi_nl: Any = (), sign: Any = 1,
                 eps: Any = 0.01, Theta: Any = 1.0 / 3.0, boundary: str = "fixed", N: Any = None) -> None:
        p = _Problems()
        if N is None:
            N = next((len(v) for v in (zeta_eps, mu, K) if np.ndim(v) == 1), 1)
        n = p.count(N)
        zeta = p.damping("zeta_eps", zeta_eps, n)
        mu_ = _per_site(p, "mu", mu, n)
        K_ = _per_site(p, "K", K, n)
        lin, nl = p.couplings("chi_l", "chi_nl", chi_l, chi_nl, n)
        values = dict(zeta_eps=zeta, mu=mu_, K=K_, chi_l=lin, chi_nl=nl, sign=p.sign(sign), eps=p.eps(eps),
                      Theta=p.positive("Theta", Theta), boundary=p.boundary(boundary), N=n)
        p.raise_if_any()
        for name, value in values.items():
            object.__setattr__(self, name, value)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Chain):
            return NotImplemented
        return _same_values(self, other)

    def __hash__(self) -> int:
        return hash(_value_key(self))

    # -- derived quantities -------------------------------------------------------------------
    @property
    def alpha(self) -> int:
        """Coupling order: number of neighbours on each side."""
        return len(self.chi_l)

    @property
    def sigma(self) -> float:
        """Detuning of Eq. "Theta": Theta = (1 + eps sigma) / 3."""
        return (3.0 * self.Theta - 1.0) / self.eps

    @functools.cached_property
    def Lambda(self) -> np.ndarray:
        """Forced amplitude Lambda_n = K_n / (2 (Theta^2 - 1)) of Eq. "Lambda", shape (N,), read-only
        (computed once per chain: every amplitude model, packing and reconstruction reads it)."""
        out = self.K / (2.0 * (self.Theta**2 - 1.0))
        out.setflags(write=False)
        return out

    @property
    def zeta(self) -> np.ndarray:
        """Physical damping ratio zeta_n = eps zeta_eps(n)."""
        return self.eps * self.zeta_eps

    @property
    def disordered_site(self) -> int:
        """The impurity: the site whose mu(n) stands furthest from the median of mu.

        Either sign of disorder is found (the paper's negative impurity and its positive one of
        Fig. "prova_de_solitonIMPpos"), also on a chain whose every site is perturbed a little
        (the robustness study); a chain with uniform mu has no impurity and gives the centre N // 2.
        This is the one rule the CLI, the studies and continuation use.
        """
        dev = np.abs(self.mu - np.median(self.mu))
        if not np.any(dev > 0.0):
            return self.N // 2
        return int(np.argmax(dev))

    def replace(self, **changes: Any) -> "Chain":
        """A new chain with some fields changed (validated again).

        Changing ``N`` alone broadcasts uniform per-site arrays to the new length; a
        non-uniform array must be given explicitly.
        """
        unknown = [k for k in changes if k not in _CHAIN_FIELDS]
        if unknown:
            raise ParameterError([(k, "unknown Chain field" + close_match(k, _CHAIN_FIELDS))
                                  for k in unknown])
        if "N" in changes and changes["N"] != self.N:
            for name in SITE_FIELDS:
                if name not in changes:
                    arr = getattr(self, name)
                    if np.all(arr == arr[0]):
                        changes[name] = float(arr[0])
                    else:
                        raise ParameterError([(name, f"is not uniform; give it explicitly with length {changes['N']}")])
        return dataclasses.replace(self, **changes)

    def replace_sites(self, **rows: Any) -> list["Chain"]:
        """Chains like this one but for their per-site arrays: ``rows[name]`` of shape (B, N) for
        ``zeta_eps``, ``mu`` or ``K`` gives chain b its row b.

        The rows are checked once, as arrays, by the checks of the constructor (finite; damping
        >= 0): the 250 chains of a Monte Carlo task in 0.5-0.9 ms here, against 8.1-9.5 ms by
        ``replace``. Each chain equals ``self.replace(**{name: rows[name][b]})``.
        """
        unknown = [k for k in rows if k not in SITE_FIELDS]
        if unknown:
            raise ParameterError([(k, f"is not a per-site field {SITE_FIELDS}" + close_match(k, SITE_FIELDS))
                                  for k in unknown])
        if not rows:
            raise ParameterError([("rows", f"give at least one per-site field of {SITE_FIELDS}")])
        first = np.shape(next(iter(rows.values())))
        if len(first) != 2:
            raise ParameterError([(next(iter(rows)), f"must have shape (chains, N = {self.N}), got shape {first}")])
        B = first[0]
        p = _Problems()
        checked = {name: (p.damping if name == "zeta_eps" else functools.partial(_per_site, p))(name, v, self.N, B)
                   for name, v in rows.items()}
        p.raise_if_any()
        arrays = {name: arr for name, arr in checked.items() if arr is not None}
        fixed = {f: getattr(self, f) for f in _CHAIN_FIELDS if f not in rows}
        out = []
        for b in range(B):
            c = object.__new__(Chain)
            # the fields __init__ sets, the rows as read-only views of the checked arrays
            c.__dict__.update(fixed)
            c.__dict__.update({name: arr[b] for name, arr in arrays.items()})
            out.append(c)
        return out

    def check_amplitude_chain(self) -> None:
        """Raise ``ParameterError`` unless the amplitude equations describe this chain.

        Theta must avoid their singularities (:func:`check_amplitude_Theta`), and every site's own
        linear stiffness 1 + eps mu_n must be > 0: the multiple-scales expansion is about the
        linear oscillator u'' + u = 0, and a site at or below zero (a case's ``disorder = -5``)
        is a double well, of which the amplitude equations say nothing (order 2 ran there and
        gave numbers). The full lattice has neither limit and does not call this.

        >>> Chain(zeta_eps=0.3, mu=[0.0, -150.0, 0.0], K=1.0, eps=0.01).check_amplitude_chain()
        Traceback (most recent call last):
        ...
        duffing_lattice.errors.ParameterError: mu: site 1: the linear stiffness 1 + eps mu_n = -0.5 (of k; a case's disorder or f is eps mu_n) is not > 0: a double well, which only the lattice model describes
        """
        check_amplitude_Theta(self.Theta)
        self.check_amplitude_stiffness()

    def check_amplitude_stiffness(self) -> None:
        """The stiffness half of :meth:`check_amplitude_chain` (batches check Theta once per value)."""
        if not _double_well(self.eps * float(self.mu.min())):
            return
        stiffness = 1.0 + self.eps * self.mu
        bad = np.flatnonzero(_double_well(self.eps * self.mu))
        sites = ", ".join(str(int(i)) for i in bad[:5]) + (" ..." if bad.size > 5 else "")
        at = f" at site {int(bad[0])}" if bad.size > 1 else ""
        raise ParameterError([("mu", f"site{'s' if bad.size > 1 else ''} {sites}: the linear stiffness 1 + eps mu_n = "
                                     f"{stiffness[bad[0]]:.6g}{at} (of k; a case's disorder or f is eps mu_n) is not > 0: "
                                     "a double well, which only the lattice model describes")])

    def to_dict(self) -> dict[str, Any]:
        """Plain Python values (JSON/TOML friendly)."""
        return {
            "N": self.N, "zeta_eps": self.zeta_eps.tolist(), "mu": self.mu.tolist(),
            "K": self.K.tolist(), "chi_l": list(self.chi_l), "chi_nl": list(self.chi_nl),
            "sign": self.sign, "eps": self.eps, "Theta": self.Theta, "boundary": self.boundary,
        }

    def __repr__(self) -> str:
        return (f"Chain(N={self.N}, sign={self.sign:+d}, eps={self.eps}, Theta={self.Theta}, "
                f"sigma={self.sigma:.4g}, alpha={self.alpha}, boundary={self.boundary!r})")


_CHAIN_FIELDS = tuple(f.name for f in dataclasses.fields(Chain))
#: The per-site fields of a Chain (arrays of length N).
SITE_FIELDS = ("zeta_eps", "mu", "K")


def _double_well(eps_mu: Any) -> Any:
    """Whether a site's linear stiffness 1 + eps mu_n is not > 0 (elementwise for arrays): the
    one bound of :meth:`Chain.check_amplitude_stiffness` and :func:`check_amplitude_chains`."""
    return eps_mu <= -1.0


def check_amplitude_chains(chains: Sequence[Chain]) -> None:
    """:meth:`Chain.check_amplitude_chain` of many chains (the first bad one in order raises):
    each Theta value checked once, the stiffness of chains of one N in one pass over their stacked
    mu rows (chain by chain it took ~4 us a chain, 2 % of an order-1 ensemble's integration)."""
    for c in {c.Theta: c for c in chains}.values():
        check_amplitude_Theta(c.Theta)
    if not chains:
        return
    if len({c.N for c in chains}) > 1:
        for c in chains:
            c.check_amplitude_stiffness()
        return
    B = len(chains)
    mu_min = np.concatenate([c.mu for c in chains]).reshape(B, -1).min(axis=1)
    low = np.flatnonzero(_double_well(np.fromiter((c.eps for c in chains), dtype=float, count=B) * mu_min))
    if low.size:
        chains[int(low[0])].check_amplitude_stiffness()


def site_rows(chains: Sequence[Chain], name: str) -> np.ndarray:
    """The per-site array ``name`` (``"Lambda"``, ``"mu"``, ``"zeta_eps"``, ``"K"``) of chains of
    one N as the rows of one (B, N) array: one concatenation (np.array of a list of rows takes
    ~2.5x as long at B = 256, N = 41), the same values."""
    N = chains[0].N if chains else 0
    if any(c.N != N for c in chains):
        raise ParameterError([("chains", f"must share N to stack their {name} rows, got N in "
                                         f"{sorted({c.N for c in chains})}")])
    return np.concatenate([getattr(c, name) for c in chains]).reshape(len(chains), N) if chains else np.empty((0, 0))


@dataclass(frozen=True, eq=False)
class PhysicalParameters:
    """Mass-normalized physical parameters of Eq. "Equação mecânica dim" (SI units).

    Parameters
    ----------
    N : int
        Number of oscillators.
    omega0 : float
        Natural angular frequency sqrt(k_l/m) in rad/s (``from_f0`` takes Hz).
    zeta : float or array_like (N,)
        Damping ratio b_n / (2 omega0 m) (the paper's ``zeta = 0.3/100``).
    beta : float
        Cubic stiffness k_nl/m in N/(kg m^3), >= 0; its sign is carried by ``sign``.
    sign : {+1, -1}
        +1 hardening, -1 softening.
    eps : float
        Perturbation parameter used for the scaling.
    C_l, C_nl : sequence of float, length alpha
        Linear (1/s^2) and cubic (N/(kg m^3)) coupling to the k-th neighbour.
    f : float or array_like (N,)
        Disorder Delta k_l(n)/m of the linear stiffness, 1/s^2.
    F : float or array_like (N,)
        Base-acceleration amplitude F_n = Omega^2 U_b, m/s^2.
    Omega : float
        Excitation angular frequency, rad/s.
    boundary : {"fixed", "free", "periodic"}
    """

    N: int
    omega0: float
    zeta: Any
    beta: float
    sign: int
    eps: float
    C_l: tuple[float, ...]
    C_nl: tuple[float, ...]
    f: Any
    F: Any
    Omega: float
    boundary: str = "fixed"

    def __post_init__(self) -> None:
        p = _Problems()
        N = p.count(self.N)
        omega0 = p.positive("omega0", self.omega0, " (rad/s)")
        zeta = p.damping("zeta", self.zeta, N)
        if not _is_real(self.beta) or self.beta < 0:
            p.add("beta", f"must be a finite number >= 0 (N/(kg m^3)); use sign=-1 for softening, got {self.beta!r}")
        sign, eps = p.sign(self.sign), p.eps(self.eps)
        C_l, C_nl = p.couplings("C_l", "C_nl", self.C_l, self.C_nl, N)
        values = dict(N=N, omega0=omega0, zeta=zeta, sign=sign, eps=eps, C_l=C_l, C_nl=C_nl,
                      f=_per_site(p, "f", self.f, N), F=_per_site(p, "F", self.F, N),
                      Omega=p.positive("Omega", self.Omega, " (rad/s)"), boundary=p.boundary(self.boundary))
        p.raise_if_any()
        for name, value in values.items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "beta", float(self.beta))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, PhysicalParameters):
            return NotImplemented
        return _same_values(self, other)

    def __hash__(self) -> int:
        return hash(_value_key(self))

    # -- convenience constructors -------------------------------------------------------------
    @classmethod
    def from_f0(cls, f0: float, **kwargs: Any) -> "PhysicalParameters":
        """Build from the natural frequency in Hz (omega0 = 2 pi f0)."""
        return cls(omega0=2.0 * math.pi * f0, **kwargs)

    @property
    def f0(self) -> float:
        return self.omega0 / (2.0 * math.pi)

    @property
    def alpha(self) -> int:
        return len(self.C_l)

    @property
    def beta_eps(self) -> float:
        return self.beta / self.eps

    @property
    def Theta(self) -> float:
        return self.Omega / self.omega0

    @property
    def length_scale(self) -> float:
        """U_n = length_scale * u_n, with length_scale = omega0 / sqrt(beta_eps) (m)."""
        if self.beta == 0:
            raise ParameterError([("beta", "beta = 0 (linear chain) has no dimensionless form; "
                                   "use the dimensional lattice equation")])
        return self.omega0 / math.sqrt(self.beta_eps)

    # -- the scaling of Appendix table "parâmetros_lattice" -----------------------------------
    def to_chain(self) -> Chain:
        """Dimensionless chain of Eq. "Eq mec normalizada"."""
        w2 = self.omega0**2
        L = self.length_scale
        return Chain(
            N=self.N,
            zeta_eps=self.zeta / self.eps,
            mu=self.f / (self.eps * w2),
            K=self.F / (L * w2),  # F sqrt(beta_eps) / omega0^3
            chi_l=tuple(c / (self.eps * w2) for c in self.C_l),
            chi_nl=tuple(c / (self.eps**2 * self.beta_eps) for c in self.C_nl),
            sign=self.sign, eps=self.eps, Theta=self.Theta, boundary=self.boundary,
        )

    @classmethod
    def from_chain(cls, chain: Chain, *, omega0: float, beta: float) -> "PhysicalParameters":
        """Inverse of :meth:`to_chain` given the two scales the chain does not fix."""
        eps = chain.eps
        w2 = omega0**2
        beta_eps = beta / eps
        L = omega0 / math.sqrt(beta_eps)
        return cls(
            N=chain.N, omega0=omega0, zeta=chain.zeta_eps * eps, beta=beta, sign=chain.sign,
            eps=eps, C_l=tuple(c * eps * w2 for c in chain.chi_l),
            C_nl=tuple(c * eps**2 * beta_eps for c in chain.chi_nl),
            f=chain.mu * eps * w2, F=chain.K * L * w2, Omega=chain.Theta * omega0,
            boundary=chain.boundary,
        )

    def displacement(self, u: Any) -> np.ndarray:
        """Physical displacement U_n(t_f) (m) from the dimensionless u_n(t)."""
        return np.asarray(u) * self.length_scale

    def time(self, t: Any) -> np.ndarray:
        """Physical time t_f (s) from the dimensionless time t = omega0 t_f."""
        return np.asarray(t) / self.omega0

    def to_dict(self) -> dict[str, Any]:
        return {
            "N": self.N, "omega0": self.omega0, "zeta": self.zeta.tolist(), "beta": self.beta,
            "sign": self.sign, "eps": self.eps, "C_l": list(self.C_l), "C_nl": list(self.C_nl),
            "f": self.f.tolist(), "F": self.F.tolist(), "Omega": self.Omega, "boundary": self.boundary,
        }
