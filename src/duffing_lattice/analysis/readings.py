"""Readings of the paper's soliton rules (Table "tab:acceptance_rates") and their distance to it.

The robustness section calls a Monte Carlo sample a soliton when it met the steady-state criterion
(Eq. "critério de regime permanente"), its amplitude at n = n_i lies in [0.25 REF, 4 REF] (REF "the
maximum amplitude obtained in the absence of uncertainties") and, "after identifying the peaks of
|A(n, t)|", the second-highest peak is at most half the highest. The text leaves open what the
band is measured on, which chain gives REF, how peaks are found, whether the impurity-free
"reference pattern" is taken off first and whether non-steady runs count. A :class:`Reading`
fixes every one of those choices; :func:`score` applies one to many stored end states at once,
without re-integration, and :func:`distance_table` ranks readings by their RMS distance to the
paper's eight percentages (:data:`PAPER_ACCEPTANCE`).

Choices that need new integrations (how Eq. "incertezas" perturbs the stiffness, which parameters
it perturbs, the start state, the order-2 terms, the full lattice) are described by
:class:`SampleSetup`; :func:`perturb` is Eq. "incertezas" under each stiffness law.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, fields
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..jit import njit
from ..params import Chain
from ..status import CONVERGED, IRREGULAR, NOT_CONVERGED, PERIODIC
from .statistics import clopper_pearson_many

#: Table "tab:acceptance_rates" of the paper: % of 1000 samples per delta that stay solitons.
PAPER_ACCEPTANCE: dict[str, dict[float, float]] = {
    "hardening": {0.01: 97.1, 0.025: 63.1, 0.05: 4.0, 0.10: 0.4},
    "softening": {0.01: 100.0, 0.025: 95.3, 0.05: 56.8, 0.10: 25.9},
}
#: Samples per delta behind each of the paper's percentages.
PAPER_SAMPLES = 1000

BAND_AMPLITUDES = ("peak", "impurity")
BAND_REFERENCES = ("nominal", "impurity_free")
PEAK_PROFILES = ("absolute", "excess")
STIFFNESS_LAWS = ("total", "disorder", "disorder_scale", "natural_frequency")
PERTURBED = ("zeta", "stiffness", "forcing")
STARTS = ("rest", "zero", "warm", "continuation")

_BOUNDED = (CONVERGED, NOT_CONVERGED, PERIODIC, IRREGULAR)


@dataclass(frozen=True)
class Reading:
    """One reading of the paper's three soliton criteria.

    Parameters
    ----------
    require_steady : bool
        The sample must meet Eq. "critério de regime permanente" (status converged). When False,
        any bounded end state counts (converged, still settling, periodic or irregular); diverged
        and failed runs never do.
    band_amplitude : {"peak", "impurity"}
        What the band [low REF, high REF] bounds: the highest amplitude of the chain max_n |A_n|
        ("peak"), or |A| at the impurity n = n_i, as the paper's equation writes it ("impurity").
    band_reference : {"nominal", "impurity_free"}
        REF is the maximum |A| of the nominal chain without uncertainty (impurity present), or of
        the impurity-free chain (the paper's "reference pattern").
    band : (low, high)
        The band in units of REF; the paper states (0.25, 4).
    peak_profile : {"absolute", "excess"}
        Peaks are looked for on |A_n| ("absolute") or on |A_n| - |A_n^free|, the excess over the
        impurity-free pattern ("excess").
    ends_are_peaks : bool
        A chain end standing above its neighbour counts as a peak (default: interior local maxima
        only, as ``scipy.signal.find_peaks`` finds them).
    prominence : float
        Least prominence of a peak, in units of the nominal REF (0: every local maximum).
    peak_at_impurity : bool
        The highest peak must sit on the impurity site (a state localized elsewhere is rejected).
    max_ratio : float
        Largest second-highest / highest peak ratio; the paper states 0.5.
    """

    require_steady: bool = True
    band_amplitude: str = "peak"
    band_reference: str = "nominal"
    band: tuple[float, float] = (0.25, 4.0)
    peak_profile: str = "absolute"
    ends_are_peaks: bool = False
    prominence: float = 0.0
    peak_at_impurity: bool = False
    max_ratio: float = 0.5

    def __post_init__(self) -> None:
        problems = []
        for name, allowed in (("band_amplitude", BAND_AMPLITUDES), ("band_reference", BAND_REFERENCES),
                              ("peak_profile", PEAK_PROFILES)):
            if getattr(self, name) not in allowed:
                problems.append((name, f"must be one of {allowed}, got {getattr(self, name)!r}"))
        lo, hi = self.band
        if not 0.0 <= lo < hi:
            problems.append(("band", f"must be (low, high) with 0 <= low < high, got {self.band!r}"))
        if not self.prominence >= 0.0:
            problems.append(("prominence", f"must be >= 0, got {self.prominence!r}"))
        if not self.max_ratio > 0.0:
            problems.append(("max_ratio", f"must be > 0, got {self.max_ratio!r}"))
        if problems:
            raise ParameterError(problems)

    def label(self) -> str:
        """A short, unique, readable name of the reading (the table's row label)."""
        lo, hi = self.band
        return (f"{'steady' if self.require_steady else 'bounded'}"
                f"|band {self.band_amplitude}/{'nom' if self.band_reference == 'nominal' else 'free'}"
                f" [{lo:g},{hi:g}]"
                f"|peaks {'abs' if self.peak_profile == 'absolute' else 'excess'}"
                f" {'ends' if self.ends_are_peaks else 'interior'} prom {self.prominence:g}"
                f"{' at-impurity' if self.peak_at_impurity else ''}"
                f"|ratio {self.max_ratio:g}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class SampleSetup:
    """The choices of a robustness run that need their own integration (same draws for all).

    stiffness_law : how Eq. "incertezas" varies the stiffness (see :func:`perturb`).
    perturbed : which of "zeta", "stiffness", "forcing" vary (the paper: all three at once).
    start : "rest" (the lattice at rest, A = -Lambda), "zero" (A = 0), "warm" (the unperturbed
        steady state) or "continuation" (delta raised in steps from the unperturbed state).
    terms : order-2 terms, "derived" or "paper".
    model : "order2" (Eq. "soliton") or "lattice" (Eq. "Eq mec normalizada", a subsample).
    """

    stiffness_law: str = "total"
    perturbed: tuple[str, ...] = PERTURBED
    start: str = "rest"
    terms: str = "derived"
    model: str = "order2"

    def __post_init__(self) -> None:
        problems = []
        if self.stiffness_law not in STIFFNESS_LAWS:
            problems.append(("stiffness_law", f"must be one of {STIFFNESS_LAWS}, got {self.stiffness_law!r}"))
        if not self.perturbed or any(p not in PERTURBED for p in self.perturbed):
            problems.append(("perturbed", f"must be a non-empty subset of {PERTURBED}, got {self.perturbed!r}"))
        if self.start not in STARTS:
            problems.append(("start", f"must be one of {STARTS}, got {self.start!r}"))
        if problems:
            raise ParameterError(problems)

    def label(self) -> str:
        return (f"{self.model}/{self.terms}|{self.stiffness_law}|{'+'.join(self.perturbed)}|from {self.start}")


def perturb(nominal: Chain, delta: float, U: NDArray[np.float64], law: str = "total",
            perturbed: Sequence[str] = PERTURBED) -> Chain:
    """Eq. "incertezas", rho(n) = rho_nominal (1 + delta U(n)), on the parameters in ``perturbed``.

    ``U`` is the (3, N) draw on [-1, 1] for damping, stiffness and forcing (in that order, as the
    study draws it), so every law and every subset shares the same random numbers. The stiffness
    laws (mu(n) = f(n) / (eps omega0^2), k_n / m = omega0^2 (1 + eps mu(n))):

    - ``"total"``: k_n = k_nominal(n) (1 + delta U), mu -> mu + delta U (1/eps + mu);
    - ``"disorder"``: only the disorder function varies, f(n) -> f(n) (1 + delta U) (sites
      without an impurity keep f = 0);
    - ``"disorder_scale"``: f(n) -> f(n) + delta U max|f|, the variation measured on the
      impurity's scale, on every site;
    - ``"natural_frequency"``: omega_n = omega_nominal(n) (1 + delta U).
    """
    U = np.asarray(U, dtype=float)
    if U.shape != (3, nominal.N):
        raise ParameterError([("U", f"must have shape (3, {nominal.N}), got {U.shape}")])
    return perturb_many(nominal, delta, U[None], law, perturbed)[0]


def perturb_many(nominal: Chain, delta: float, U: NDArray[np.float64], law: str = "total",
                 perturbed: Sequence[str] = PERTURBED) -> list[Chain]:
    """:func:`perturb` of B draws at once, ``U`` of shape (B, 3, N): the same arithmetic on (B, N)
    rows, so chain b equals ``perturb(nominal, delta, U[b], ...)`` bitwise."""
    U = np.asarray(U, dtype=float)
    if U.ndim != 3 or U.shape[1:] != (3, nominal.N):
        raise ParameterError([("U", f"must have shape (samples, 3, {nominal.N}), got {U.shape}")])
    if law not in STIFFNESS_LAWS:
        raise ParameterError([("law", f"must be one of {STIFFNESS_LAWS}, got {law!r}")])
    d_zeta, d_k, d_F = (delta if p in perturbed else 0.0 for p in PERTURBED)
    eps, mu = nominal.eps, nominal.mu
    Uz, Uk, UF = U[:, 0], U[:, 1], U[:, 2]
    if law == "total":
        mu = mu + d_k * Uk * (1.0 / eps + mu)
    elif law == "disorder":
        mu = mu * (1.0 + d_k * Uk)
    elif law == "disorder_scale":
        mu = mu + d_k * Uk * float(np.max(np.abs(mu)))
    else:
        mu = ((1.0 + eps * mu) * (1.0 + d_k * Uk) ** 2 - 1.0) / eps
    return nominal.replace_sites(zeta_eps=nominal.zeta_eps * (1.0 + d_zeta * Uz), mu=mu, K=nominal.K * (1.0 + d_F * UF))


def local_maxima(P: NDArray[np.float64], ends_are_peaks: bool = False,
                 prominences: bool = True) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Local maxima of each row of ``P`` (samples, N) and their prominences.

    The same peaks and prominences as ``scipy.signal.find_peaks`` / ``peak_prominences`` row by
    row (a flat top is one peak at its middle), by their algorithms in one compiled pass over the
    rows (:func:`_row_peaks`); with ``ends_are_peaks`` each row is padded as
    :func:`analysis.localization.profile_peaks` pads it. Returns (mask (samples, N), prominence
    (samples, N), NaN off the peaks; all NaN when ``prominences`` is False).
    """
    X = np.atleast_2d(np.asarray(P, dtype=float))
    if ends_are_peaks:
        m = np.min(X, axis=1, keepdims=True)
        pad = m - 1.0 - np.abs(m)
        X = np.concatenate([pad, X, pad], axis=1)
    X = np.ascontiguousarray(X)
    mask = np.zeros(X.shape, bool)
    prom = np.full(X.shape, np.nan)
    _row_peaks(X, bool(prominences), mask, prom)
    if ends_are_peaks:
        return mask[:, 1:-1], prom[:, 1:-1]
    return mask, prom


@njit
def _row_peaks(X: NDArray[np.float64], want_prominences: bool, mask: NDArray[np.bool_],
               prom: NDArray[np.float64]) -> None:  # pragma: no cover - runs compiled
    """:func:`local_maxima` of every row of X into ``mask`` and ``prom``: scipy's
    ``_local_maxima_1d`` (a flat top scanned up to the last sample, its middle the peak) and
    ``_peak_prominences`` without a window (extend each side while values stay <= the peak; the
    prominence is the peak less the higher of the two minima). The numpy version it replaces
    (masks over every sample, then a row of work per peak) took 13.9 ms for 1000 profiles of 41
    sites against 0.54 ms, ~0.4 s of a robustness finalize (96 calls)."""
    S, M = X.shape
    for r in range(S):
        i = 1
        while i < M - 1:
            if X[r, i - 1] < X[r, i]:
                ahead = i + 1
                while ahead < M - 1 and X[r, ahead] == X[r, i]:
                    ahead += 1
                if X[r, ahead] < X[r, i]:
                    peak = (i + ahead - 1) // 2
                    mask[r, peak] = True
                    if want_prominences:
                        top = X[r, peak]
                        left_min = top
                        k = peak
                        while k >= 0 and X[r, k] <= top:
                            left_min = min(left_min, X[r, k])
                            k -= 1
                        right_min = top
                        k = peak
                        while k < M and X[r, k] <= top:
                            right_min = min(right_min, X[r, k])
                            k += 1
                        prom[r, peak] = top - max(left_min, right_min)
                    i = ahead
            i += 1


def score(A: NDArray[Any], status: NDArray[Any], reference: NDArray[Any], impurity_free: NDArray[Any],
          impurity_site: int, reading: Reading = Reading()) -> NDArray[np.bool_]:
    """Which samples are solitons under ``reading``.

    Parameters
    ----------
    A : (samples, N) complex or real
        End state A_n (or |A_n|) of each sample.
    status : (samples,) int
        Status codes (:class:`duffing_lattice.status.Status`).
    reference, impurity_free : (N,)
        A_n (or |A_n|) of the nominal chain without uncertainty and of the impurity-free chain.
    impurity_site : int
        n_i, the site of the intended disorder (``Chain.disordered_site`` of the nominal chain).
    """
    return score_many(A, status, reference, impurity_free, impurity_site, [reading])[0]


def score_many(A: NDArray[Any], status: NDArray[Any], reference: NDArray[Any], impurity_free: NDArray[Any],
               impurity_site: int, readings: Sequence[Reading]) -> NDArray[np.bool_]:
    """:func:`score` for many readings of the same samples, (readings, samples); the peak search
    is done once per peak profile and end convention."""
    amp = np.abs(np.atleast_2d(np.asarray(A)))
    st = np.asarray(status).reshape(-1)
    ref = np.abs(np.asarray(reference)).reshape(-1)
    free = np.abs(np.asarray(impurity_free)).reshape(-1)
    S, N = amp.shape
    if st.shape != (S,) or ref.shape != (N,) or free.shape != (N,):
        raise ParameterError([("A", f"shapes must be (S, N), (S,), (N,), (N,); got {amp.shape}, {st.shape}, "
                                    f"{ref.shape}, {free.shape}")])
    if not 0 <= impurity_site < N:
        raise ParameterError([("impurity_site", f"must be in [0, {N}), got {impurity_site}")])
    finite = np.all(np.isfinite(amp), axis=1)
    amp = np.where(finite[:, None], amp, 0.0)
    steady = finite & (st == CONVERGED)
    bounded = finite & np.isin(st, _BOUNDED)
    REF_nom = float(np.max(ref))
    REFS = {"nominal": REF_nom, "impurity_free": float(np.max(free))}
    band_x = {"peak": np.max(amp, axis=1), "impurity": amp[:, impurity_site]}
    profiles = {"absolute": amp, "excess": amp - free[None, :]}
    peaks: dict[tuple[str, bool, bool], tuple[NDArray[np.bool_], NDArray[np.float64]]] = {}
    tops: dict[tuple[str, bool, float], tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]] = {}
    out = np.zeros((len(readings), S), bool)
    for k, rd in enumerate(readings):
        ok = (steady if rd.require_steady else bounded).copy()
        lo, hi = rd.band
        REF = REFS[rd.band_reference]
        x = band_x[rd.band_amplitude]
        ok &= (lo * REF <= x) & (x <= hi * REF)
        spatial = (rd.peak_profile, rd.ends_are_peaks, rd.prominence)     # max_ratio aside: one search
        if spatial not in tops:
            tops[spatial] = _two_highest_peaks(profiles[rd.peak_profile], rd, REF_nom, peaks)
        n_peaks, ratio, top = tops[spatial]
        ok &= (n_peaks >= 1) & np.isfinite(ratio) & (ratio <= rd.max_ratio)
        if rd.peak_at_impurity:
            ok &= top == impurity_site
        out[k] = ok
    return out


def _two_highest_peaks(P: NDArray[np.float64], rd: Reading, REF_nom: float,
                       peaks: dict[tuple[str, bool, bool], tuple[NDArray[np.bool_], NDArray[np.float64]]]
                       ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
    """The second-peak reading of profiles ``P`` under one peak convention (profile, ends,
    prominence): (number of peaks, second-highest / highest peak, site of the highest peak), the
    ratio 0.0 with fewer than two peaks and NaN when the highest is not positive; a reading passes
    with at least one peak and a finite ratio <= its ``max_ratio``.

    The highest peak is the first site of the largest value (as a stable sort of the values puts
    it first); the second-highest value is the largest once that site is left out (a tie gives the
    same value twice)."""
    S, N = P.shape
    need_prom = rd.prominence > 0.0
    key = (rd.peak_profile, rd.ends_are_peaks, need_prom)
    if key not in peaks:
        peaks[key] = local_maxima(P, rd.ends_are_peaks, prominences=need_prom)
    mask, prom = peaks[key]
    if need_prom:
        mask = mask & (prom >= rd.prominence * REF_nom)       # NaN (no peak) compares False
    n_peaks = mask.sum(axis=1)
    vals = np.where(mask, P, -np.inf)
    rows = np.arange(S)
    top = np.argmax(vals, axis=1)
    v1 = vals[rows, top]
    vals[rows, top] = -np.inf
    v2 = vals.max(axis=1) if N > 1 else np.full(S, -np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(n_peaks >= 2, np.where(v1 > 0, v2 / np.where(v1 > 0, v1, 1.0), np.nan), 0.0)
    return n_peaks, ratio, top


#: The choices :func:`enumerate_readings` combines (the paper's band and ratio are kept fixed).
CHOICES: dict[str, tuple[Any, ...]] = {
    "require_steady": (True, False),
    "band_amplitude": BAND_AMPLITUDES,
    "band_reference": BAND_REFERENCES,
    "peak_profile": PEAK_PROFILES,
    "ends_are_peaks": (False, True),
    "prominence": (0.0, 0.01, 0.05, 0.1),
    "peak_at_impurity": (False, True),
}


def enumerate_readings(choices: Mapping[str, Iterable[Any]] | None = None, **fixed: Any) -> list[Reading]:
    """Every combination of ``choices`` (default :data:`CHOICES`), other fields from ``fixed``."""
    ch = dict(CHOICES if choices is None else choices)
    names = {f.name for f in fields(Reading)}
    bad = [k for k in list(ch) + list(fixed) if k not in names]
    if bad:
        raise ParameterError([("choices", f"unknown Reading fields {bad}")])
    keys = list(ch)
    return [Reading(**fixed, **dict(zip(keys, combo, strict=True))) for combo in itertools.product(*(tuple(ch[k]) for k in keys))]


def rms_distance(rates: Mapping[str, Mapping[float, float]], paper: Mapping[str, Mapping[float, float]] = PAPER_ACCEPTANCE,
                 regimes: Sequence[str] | None = None) -> float:
    """RMS difference in percentage points between ``rates`` (%) and the paper's cells."""
    regs = list(paper) if regimes is None else list(regimes)
    d = [rates[r][dl] - paper[r][dl] for r in regs for dl in paper[r]]
    return float(np.sqrt(np.mean(np.square(d)))) if d else float("nan")


@dataclass(frozen=True)
class ScoredReading:
    """One reading's rates (%), intervals (%) and distances (percentage points) to the paper."""

    setup: str
    reading: Reading
    accepted: dict[str, dict[float, int]]
    samples: dict[str, dict[float, int]]
    rates: dict[str, dict[float, float]]
    ci: dict[str, dict[float, tuple[float, float]]]
    distance: float
    distance_regime: dict[str, float]
    name: str = ""


def _percent(ci: tuple[float, float]) -> tuple[float, float]:
    return (100.0 * ci[0], 100.0 * ci[1])


def score_store(data: Mapping[str, Mapping[str, Any]], readings: Sequence[Reading], setup: str = "",
                names: Mapping[Reading, str] | None = None) -> list[ScoredReading]:
    """Rates of many readings over stored samples (one :class:`ScoredReading` each).

    ``data[regime]`` holds ``A`` (deltas, samples, N), ``status`` (deltas, samples), ``reference``
    and ``impurity_free`` (N,), ``impurity_site`` and ``deltas`` (the delta values, matching the
    paper's keys). ``names`` gives a rule-set name to some readings (e.g. ``{Reading(): "literal"}``).
    """
    readings = list(readings)
    names = dict(names or {})
    acc: dict[str, dict[float, NDArray[np.int64]]] = {}
    n: dict[str, dict[float, int]] = {}
    for regime, d in data.items():
        acc[regime], n[regime] = {}, {}
        for i, dl in enumerate(d["deltas"]):
            ok = score_many(d["A"][i], d["status"][i], d["reference"], d["impurity_free"],
                            int(d["impurity_site"]), readings)
            acc[regime][float(dl)] = ok.sum(axis=1)
            n[regime][float(dl)] = int(ok.shape[1])
    # every reading's interval in every cell at once
    lo_hi = {r: {dl: clopper_pearson_many(v, n[r][dl]) for dl, v in by.items()} for r, by in acc.items()}
    out = []
    for k, rd in enumerate(readings):
        accepted = {r: {dl: int(v[k]) for dl, v in by.items()} for r, by in acc.items()}
        rates = {r: {dl: 100.0 * accepted[r][dl] / n[r][dl] for dl in by} for r, by in acc.items()}
        ci = {r: {dl: _percent((float(lo_hi[r][dl][0][k]), float(lo_hi[r][dl][1][k]))) for dl in by}
              for r, by in acc.items()}
        regs = [r for r in PAPER_ACCEPTANCE if r in rates and all(dl in rates[r] for dl in PAPER_ACCEPTANCE[r])]
        dist_reg = {r: rms_distance(rates, regimes=[r]) for r in regs}
        # The joint distance needs every regime of the paper's table; one regime alone has only its own.
        dist = rms_distance(rates) if len(regs) == len(PAPER_ACCEPTANCE) else float("nan")
        out.append(ScoredReading(setup, rd, accepted, {r: dict(v) for r, v in n.items()}, rates,
                                 ci, dist, dist_reg, names.get(rd, "")))
    return out


def distance_table(scored: Sequence[ScoredReading], key: str | None = None) -> list[ScoredReading]:
    """``scored`` sorted by distance (joint, or to one regime with ``key``), the literal reading
    always kept: callers print the head of the list plus every row named ``"literal"``."""
    def d(s: ScoredReading) -> float:
        v = s.distance if key is None else s.distance_regime.get(key, float("nan"))
        return v if np.isfinite(v) else float("inf")
    return sorted(scored, key=d)


def table_rows(scored: Sequence[ScoredReading], top: int | None = 10, key: str | None = None,
               always: Sequence[str] = ("literal",)) -> list[dict[str, Any]]:
    """Flat rows (one per reading) of the sorted table: the ``top`` closest, then every row whose
    ``name`` is in ``always`` (the literal reading is always shown)."""
    ranked = distance_table(scored, key)
    rows = []
    for rank, s in enumerate(ranked):
        if top is not None and rank >= top and s.name not in always:
            continue
        row: dict[str, Any] = {"rank": rank + 1, "name": s.name, "setup": s.setup, "reading": s.reading.label(),
                               "distance": s.distance}
        for r, dr in s.distance_regime.items():
            row[f"distance_{r}"] = dr
        for r, by in s.rates.items():
            for dl, v in by.items():
                lo, hi = s.ci[r][dl]
                row[f"{r[0]}{100 * dl:g}"] = v
                row[f"{r[0]}{100 * dl:g}_ci"] = f"[{lo:.1f}, {hi:.1f}]"
        rows.append(row)
    return rows


def markdown(rows: Sequence[Mapping[str, Any]]) -> str:
    """A Markdown table of :func:`table_rows` (rates with their 95 % intervals)."""
    if not rows:
        return ""
    rate_cols: list[str] = []
    for r in rows:
        rate_cols += [k for k in r if k[0] in "hs" and k[1:].replace(".", "").isdigit() and k not in rate_cols]
    rate_cols.sort(key=lambda k: (k[0], float(k[1:])))
    head = ["rank", "setup", "reading", "RMS", "RMS h", "RMS s"] + rate_cols

    def esc(text: str) -> str:
        # The labels separate their parts with "|", which would end a Markdown cell.
        return text.replace("|", "\\|")

    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [str(r["rank"]), esc(r["setup"]), (f"**{r['name']}** " if r["name"] else "") + esc(r["reading"]),
                 f"{r['distance']:.1f}", f"{r.get('distance_hardening', float('nan')):.1f}",
                 f"{r.get('distance_softening', float('nan')):.1f}"]
        cells += [f"{r[c]:.1f} {r[c + '_ci']}" if c in r else "-" for c in rate_cols]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    """:func:`table_rows` as CSV text (one header line, the union of the rows' keys)."""
    import csv
    import io

    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


#: Named rule sets (``--rules NAME``). "literal" is the default: the paper's text read word for
#: word (steady, max|A| in [0.25, 4] REF_nominal, second-highest interior local maximum of |A_n|
#: at most half the highest). The fits are the readings closest to Table "tab:acceptance_rates"
#: over 1000 samples per delta (derived terms); each comes with the :class:`SampleSetup` it was
#: fitted under in :data:`RULE_SET_SETUPS`.
RULE_SETS: dict[str, Reading] = {
    "literal": Reading(),
    # Peaks of the excess over the impurity-free pattern (the flat bulk at 41 % of the central
    # peak no longer competes), chain ends counted, prominence >= 0.1 REF; REF and the band
    # [0.25, 4] from the impurity-free chain. Hardening 100.0 / 63.0 / 4.3 / 0.3 % (RMS 1.5 pp),
    # the same from any start state; it rejects the softening soliton (its peak is 28 x the
    # impurity-free maximum, far above 4 REF).
    "paper-hardening-fit": Reading(band_reference="impurity_free", peak_profile="excess", ends_are_peaks=True,
                                   prominence=0.1),
    # Any bounded end state (periodic and irregular runs count), |A| at the impurity in
    # [0.25, 4] REF_nominal, peaks of |A_n| with prominence >= 0.05 REF. With delta raised in
    # steps from the unperturbed state (start = "continuation", 4 steps): softening
    # 99.1 / 78.5 / 63.9 / 25.5 % (RMS 9.1 pp; 10 steps: 99.2 / 80.1 / 66.0 / 25.6 %, 8.9 pp).
    # The 2.5 % cell stays 15 to 17 points short under every reading tried.
    "paper-softening-fit": Reading(require_steady=False, band_amplitude="impurity", prominence=0.05),
    # One reading for both regimes (continuation start): bounded, max|A| in [0.25, 4] REF_nominal,
    # peaks of the excess over the impurity-free pattern, the highest on the impurity.
    # RMS 7.4 pp (hardening 5.2: its 5 % cell is 13.7 against 4.0; softening 9.2).
    "paper-fit": Reading(require_steady=False, peak_profile="excess", peak_at_impurity=True),
}

#: The integration each named rule set was fitted under (the study options it assumes).
RULE_SET_SETUPS: dict[str, SampleSetup] = {
    "literal": SampleSetup(),
    "paper-hardening-fit": SampleSetup(),
    "paper-softening-fit": SampleSetup(start="continuation"),
    "paper-fit": SampleSetup(start="continuation"),
}


def rule_set(name: str) -> Reading:
    """The named rule set (``--rules NAME``); ParameterError naming the known ones otherwise."""
    if name not in RULE_SETS:
        raise ParameterError([("rules", f"unknown rule set {name!r}; known: {sorted(RULE_SETS)}")])
    return RULE_SETS[name]
