"""Monte Carlo robustness (Figs. "PerturbedHardening", "PerturbedSoftening", Table
"tab:acceptance_rates").

Eq. "incertezas": rho(n) = rho_nominal + delta rho_nominal U(n), U uniform on [-1, 1], drawn
independently per site for the damping zeta_n, the linear stiffness (natural frequency, acting
through mu(n)) and the forcing K_n, all at once. delta is read as a relative variation
(model notes). Each sample draws from ``SeedSequence(seed, spawn_key=(regime, delta, sample))``;
the same draws serve both order-2 variants (``terms``), so they are compared pairwise.

Stored raw per sample: status, |A_n| and its phase (the complex end state), u amplitude (Eq.
"solu_1DOF"), E_c, end time, nfev; and, one task per (terms, regime), the nominal chain and the
impurity-free one (complex profiles) and the impurity site n_i. ``finalize`` solves nothing: it
derives everything else from the store: REF (the nominal maximum |A|), the soliton classification
with the named rule set ``rules`` (analysis/readings.py; default the literal reading) and with
the open variants, acceptance rates with Clopper-Pearson 95 % intervals, mean / SD profiles over
the accepted samples and their RSD, and (``readings = true``) the readings step of issue 13: every
reading of :func:`~duffing_lattice.analysis.readings.enumerate_readings` scored on the same stored
samples, with its RMS distance to Table "tab:acceptance_rates" (:func:`readings_tables`).

Options that need their own integration, on the same draws (common random numbers): the
stiffness law and the perturbed parameters of Eq. "incertezas" (``readings.perturb``), the start
state (``rest``: A = -Lambda, the lattice at rest; ``zero``; ``warm``: the unperturbed steady
state; ``continuation``: delta raised in ``continuation_steps`` equal steps from it) and the model
(``lattice``: Eq. "Eq mec normalizada" from u = u' = 0 on the first ``lattice_samples`` samples,
|A_n| = |u_n at 3 Theta| / 2 over the last 300 periods, steady when max|y(t_end) - y(t_end - T)| /
max|y| < 1e-3, else periodic).
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from collections.abc import Sequence
from types import MappingProxyType
from typing import Annotated, Any, Literal

import numpy as np
import xarray as xr
from pydantic import Field, Strict, model_validator

from ..analysis import readings as rd
from ..analysis.localization import SolitonRule, peak_ratios
from ..analysis.statistics import clopper_pearson, clopper_pearson_many, rsd
from ..errors import ParameterError
from ..params import Chain
from ..solvers.results import observable_attrs
from ..status import Status
from .base import Study, Task, TaskResult, Var, chunks, register, sample_rng, status_var
from .common import REGIMES, Solved, chain_problems, raise_problems, regime_chain, sample_failures, solve_many
from .fields import Backend, Distinct, NonEmpty, NonNegInt, PosInt, Positive, Regimes, StudyConfig, Terms

RULE_VARIANTS = {
    "literal": SolitonRule(),
    "ends_are_peaks": SolitonRule(ends_are_peaks=True),
    "subtract_reference": SolitonRule(subtract_reference=True),
    "prominence_0.05": SolitonRule(prominence=0.05),
}

#: The same variants as readings of analysis/readings.py (a test checks them against
#: ``classify_soliton`` sample by sample).
VARIANT_READINGS = {
    "literal": rd.Reading(),
    "ends_are_peaks": rd.Reading(ends_are_peaks=True),
    "subtract_reference": rd.Reading(peak_profile="excess"),
    "prominence_0.05": rd.Reading(prominence=0.05),
}

StiffnessLaw = Literal["total", "disorder", "disorder_scale", "natural_frequency"]
Perturbed = Literal["zeta", "stiffness", "forcing"]
Start = Literal["rest", "zero", "warm", "continuation"]
RobustnessModel = Literal["order1", "order2", "lattice"]

#: A relative variation: 1 + delta U must stay positive for damping, stiffness and forcing.
Delta = Annotated[float, Strict(), Field(ge=0.0, lt=1.0)]


class RobustnessConfig(StudyConfig):
    """Settings of the robustness study (defaults: the paper's Table "tab:acceptance_rates")."""

    regimes: Regimes = ("hardening", "softening")
    Theta_hardening: Positive = 0.336
    Theta_softening: Positive = 0.312
    deltas: Annotated[tuple[Delta, ...], NonEmpty, Distinct] = (0.01, 0.025, 0.05, 0.10)
    samples: PosInt = 1000
    seed: NonNegInt = 20261214
    model: RobustnessModel = "order2"
    terms: Annotated[tuple[Terms, ...], NonEmpty, Distinct] = ("derived", "paper")
    #: How Eq. "incertezas" varies the stiffness (``analysis.readings.perturb``).
    stiffness_law: StiffnessLaw = "total"
    #: Which parameters vary (the paper: all three at once).
    perturbed: Annotated[tuple[Perturbed, ...], NonEmpty, Distinct] = ("zeta", "stiffness", "forcing")
    start: Start = "rest"
    continuation_steps: PosInt = 4
    #: model = "lattice": samples per delta (the first of the draws) and time samples per period.
    lattice_samples: PosInt = 200
    lattice_samples_per_period: PosInt = 40
    #: The named rule set of ``soliton`` / ``accepted`` and of the profiles (``analysis.readings.RULE_SETS``).
    rules: Annotated[str, Strict()] = "literal"
    #: Run the readings step (issue 13) in finalize.
    readings: Annotated[bool, Strict()] = True
    t_max_periods: Positive = 500.0
    chunk: PosInt = 250
    case: dict[str, Any] = Field(default_factory=dict)
    backend: Backend = "fast"

    QUICK = MappingProxyType({"samples": 12, "chunk": 6, "terms": ["derived"]})

    @model_validator(mode="after")
    def _chains(self) -> RobustnessConfig:
        p: list[tuple[str, str]] = []
        for r in self.regimes:
            p += chain_problems(r, self.case, {"Theta": (f"Theta_{r}", getattr(self, f"Theta_{r}"))})
        if self.rules not in rd.RULE_SETS:
            p.append(("rules", f"unknown rule set {self.rules!r}; known: {sorted(rd.RULE_SETS)}"))
        if self.model == "lattice" and len(self.terms) > 1:
            p.append(("terms", "the lattice model has no order-2 terms: set terms = [\"derived\"] with model = \"lattice\""))
        if self.model == "lattice" and self.start != "rest":
            p.append(("start", "the lattice model starts from rest (u = u' = 0): set start = \"rest\""))
        raise_problems(p)
        return self

    @property
    def n_samples(self) -> int:
        """Samples per delta actually run: ``samples``, or ``lattice_samples`` (at most) for the lattice."""
        return min(self.samples, self.lattice_samples) if self.model == "lattice" else self.samples

    def setup(self, terms: str) -> rd.SampleSetup:
        """The integration choices of this run (the readings table's ``setup`` column)."""
        return rd.SampleSetup(stiffness_law=self.stiffness_law, perturbed=tuple(self.perturbed), start=self.start,
                              terms=terms, model=self.model)


def perturbed_chain(nominal: Chain, delta: float, rng: np.random.Generator, stiffness_law: str = "total",
                    perturbed: tuple[str, ...] = rd.PERTURBED) -> Chain:
    """One sample of Eq. "incertezas": the (3, N) draw U on [-1, 1] for damping, stiffness and forcing
    (in that order, whatever is perturbed), applied by :func:`analysis.readings.perturb`.

    ``stiffness_law="total"``: k_n = k_nominal(n) (1 + delta U) with k_nominal/m = omega0^2 + f(n), so
    mu(n) -> mu(n) + delta U (1/eps + mu(n)). ``"disorder"``: only the disorder function varies,
    f(n) -> f(n) (1 + delta U); ``"disorder_scale"`` and ``"natural_frequency"``: see ``perturb``.
    """
    return perturbed_chains(nominal, delta, [rng], stiffness_law, perturbed)[0]


def perturbed_chains(nominal: Chain, delta: float, rngs: Sequence[np.random.Generator], stiffness_law: str = "total",
                     perturbed: tuple[str, ...] = rd.PERTURBED) -> list[Chain]:
    """:func:`perturbed_chain` for one generator a sample (:func:`analysis.readings.perturb_many`:
    the same chains, in one pass over the (samples, 3, N) draws)."""
    U = np.stack([rng.uniform(-1.0, 1.0, (3, nominal.N)) for rng in rngs]) if rngs else np.empty((0, 3, nominal.N))
    return rd.perturb_many(nominal, delta, U, stiffness_law, perturbed)


def _lattice_end_states(chains: list[Chain], spp: int, periods: float) -> dict[str, np.ndarray]:
    """The full lattice (Eq. "Eq mec normalizada") from rest: complex A_n = (u_n at 3 Theta) / 2
    over the last 300 periods, status converged when max|y(t_end) - y(t_end - T)| / max|y| < 1e-3,
    periodic when bounded but not T-periodic, else the integrator's own (diverged, failed)."""
    from ..solvers.batched import integrate_batch

    T = 2 * np.pi / chains[0].Theta
    t_end = periods * T
    window = min(300.0, 0.6 * periods)
    r = integrate_batch("lattice", chains, "rest", t_end, window=(t_end - window * T, T / spp, int(window * spp)),
                        harmonics=(3,), t_record=t_end - T)
    A = r.harmonic(3) / 2.0
    reached = np.isin(r.status, (int(Status.CONVERGED), int(Status.NOT_CONVERGED))) & np.all(np.isfinite(A), axis=1)
    with np.errstate(invalid="ignore"):
        steady = reached & (r.periodicity_residual < 1e-3)
    status = np.where(steady, int(Status.CONVERGED), np.where(reached, int(Status.PERIODIC), r.status)).astype(np.int8)
    u = r.max_abs if r.max_abs is not None else np.full(A.shape, np.nan)
    return {"status": status, "A": A, "u_amplitude": np.asarray(u, float), "E_c": np.full(A.shape, np.nan),
            "t_end": np.asarray(r.t, float), "nfev": np.asarray(r.nfev, np.int64)}


@register
class Robustness(Study[RobustnessConfig]):
    name = "robustness"
    title = "Monte Carlo robustness of the soliton to parameter uncertainty (Eq. incertezas)"
    Config = RobustnessConfig

    def nominal(self, cfg: RobustnessConfig, regime: str) -> Chain:
        return regime_chain(regime, cfg.case, Theta=getattr(cfg, f"Theta_{regime}"))

    def t_max(self, cfg: RobustnessConfig, nominal: Chain) -> float:
        return cfg.t_max_periods * 2 * np.pi / nominal.Theta

    def layout(self, cfg: RobustnessConfig) -> tuple[dict[str, np.ndarray], dict[str, Var]]:
        N = self.nominal(cfg, cfg.regimes[0]).N
        coords = {"terms": np.array(cfg.terms), "regime": np.array(cfg.regimes),
                  "delta": np.array(cfg.deltas, dtype=float), "sample": np.arange(cfg.n_samples),
                  "site": np.arange(N)}
        d = ("terms", "regime", "delta", "sample")
        r = ("terms", "regime")
        phase = observable_attrs("A_phase")
        variables = {
            "status": status_var(d),
            "A_abs": Var(d + ("site",), np.float64, observable_attrs("A_abs")),
            "A_phase": Var(d + ("site",), np.float64, phase),
            "u_amplitude": Var(d + ("site",), np.float64, observable_attrs("u_amplitude")),
            "E_c": Var(d + ("site",), np.float64, observable_attrs("E_c")),
            "t_end": Var(d, np.float64, observable_attrs("t_end")),
            "nfev": Var(d, np.int64, observable_attrs("nfev")),
            # The nominal chain (REF) and the impurity-free one (the paper's "reference pattern").
            "reference_status": status_var(r),
            "reference_A_abs": Var(r + ("site",), np.float64, {"long_name": "|A_n| without uncertainty", "units": "1"}),
            "reference_A_phase": Var(r + ("site",), np.float64, {**phase, "long_name": "arg A_n without uncertainty"}),
            "reference_u_amplitude": Var(r + ("site",), np.float64,
                                         {"long_name": "u amplitude without uncertainty", "units": "1"}),
            "clean_status": status_var(r),
            "clean_A_abs": Var(r + ("site",), np.float64,
                               {"long_name": "|A_n| of the impurity-free chain (reference pattern)", "units": "1"}),
            "clean_A_phase": Var(r + ("site",), np.float64, {**phase, "long_name": "arg A_n of the impurity-free chain"}),
            "impurity_site": Var(r, np.int64, {"long_name": "n_i, the site of the intended disorder (Chain.disordered_site)"}),
        }
        return coords, variables

    SAMPLE_VARS = ("status", "A_abs", "A_phase", "u_amplitude", "E_c", "t_end", "nfev")
    REFERENCE_VARS = ("reference_status", "reference_A_abs", "reference_A_phase", "reference_u_amplitude",
                      "clean_status", "clean_A_abs", "clean_A_phase", "impurity_site")

    def tasks(self, cfg: RobustnessConfig) -> list[Task]:
        out = []
        i = 0
        for it, _ in enumerate(cfg.terms):
            for ir, _ in enumerate(cfg.regimes):
                for idl, _ in enumerate(cfg.deltas):
                    for s0, s1 in chunks(cfg.n_samples, cfg.chunk):
                        out.append(Task(i, {"terms": (it, it + 1), "regime": (ir, ir + 1), "delta": (idl, idl + 1),
                                            "sample": (s0, s1)}, {"kind": "samples"}, self.SAMPLE_VARS))
                        i += 1
        # The references: a task each, stored and resumed like the samples (finalize only reads).
        for it, _ in enumerate(cfg.terms):
            for ir, _ in enumerate(cfg.regimes):
                out.append(Task(i, {"terms": (it, it + 1), "regime": (ir, ir + 1)}, {"kind": "reference"},
                                self.REFERENCE_VARS))
                i += 1
        return out

    def schedule(self, cfg: RobustnessConfig, tasks: list[Task]) -> list[Task]:
        # Timed per task (250 samples, two cores): softening 0.52-1.40 s, hardening 0.31-0.49 s,
        # longer as delta grows in both; in listed order one worker was left alone with the last
        # softening delta = 0.1 task at the end. So: softening first, larger delta first. The
        # references go first of all: they take 0.01 s.
        def key(t: Task) -> tuple[int, bool, float, int]:
            if t.payload["kind"] == "reference":
                return (0, False, 0.0, t.id)
            return (1, cfg.regimes[t.region["regime"][0]] != "softening", -cfg.deltas[t.region["delta"][0]], t.id)
        return sorted(tasks, key=key)

    def _solve(self, cfg: RobustnessConfig, chains: list[Chain], terms: str, nominal: Chain,
               A0s: list[Any] | None = None) -> Solved:
        if cfg.model == "lattice":
            return Solved(_lattice_end_states(chains, cfg.lattice_samples_per_period, cfg.t_max_periods))
        return solve_many(chains, model=cfg.model, terms=terms, t_max=self.t_max(cfg, nominal), backend=cfg.backend,
                          A0s=A0s)

    def compute(self, cfg: RobustnessConfig, task: Task) -> TaskResult:
        it, ir = task.region["terms"][0], task.region["regime"][0]
        regime, terms = cfg.regimes[ir], cfg.terms[it]
        nominal = self.nominal(cfg, regime)
        if task.payload["kind"] == "reference":
            # The references come from the same model as the samples (lattice REF from the lattice).
            r = self._solve(cfg, [nominal, nominal.replace(mu=0.0)], terms, nominal)
            return TaskResult({"reference_status": r["status"][:1].reshape(1, 1),
                               "reference_A_abs": np.abs(r["A"][0]).reshape(1, 1, -1),
                               "reference_A_phase": np.angle(r["A"][0]).reshape(1, 1, -1),
                               "reference_u_amplitude": r["u_amplitude"][0].reshape(1, 1, -1),
                               "clean_status": r["status"][1:].reshape(1, 1),
                               "clean_A_abs": np.abs(r["A"][1]).reshape(1, 1, -1),
                               "clean_A_phase": np.angle(r["A"][1]).reshape(1, 1, -1),
                               "impurity_site": np.array([[_impurity_site(nominal)]], np.int64)},
                              sample_failures(r.failures, lambda i: f"{terms}/{regime}/"
                                              + ("reference" if i == 0 else "clean")))
        idl = task.region["delta"][0]
        delta = cfg.deltas[idl]
        s0, s1 = task.region["sample"]
        perturbed = tuple(cfg.perturbed)

        def draw(d: float) -> list[Chain]:
            # The regime and delta indices come from the config order, not the task split; every
            # start state and law uses the same draws (a fresh generator per sample and step).
            return perturbed_chains(nominal, d, [sample_rng(cfg.seed, REGIMES.index(regime), idl, s)
                                                 for s in range(s0, s1)], cfg.stiffness_law, perturbed)

        B = s1 - s0
        if cfg.start in ("rest", "zero") or cfg.model == "lattice":
            r = self._solve(cfg, draw(delta), terms, nominal, [cfg.start] * B)
        else:
            # warm / continuation: from the unperturbed steady state (solved once per task).
            A_nom = self._solve(cfg, [nominal], terms, nominal)["A"][0]
            A0s: list[Any] = [A_nom if np.all(np.isfinite(A_nom)) else "rest"] * B
            steps = cfg.continuation_steps if cfg.start == "continuation" else 1
            for j in range(1, steps + 1):
                r = self._solve(cfg, draw(delta * j / steps), terms, nominal, A0s)
                A0s = [a if np.all(np.isfinite(a)) else "rest" for a in r["A"]]
        sh = (1, 1, 1, B)
        return TaskResult({"status": r["status"].reshape(sh), "A_abs": np.abs(r["A"]).reshape(sh + (-1,)),
                           "A_phase": np.angle(r["A"]).reshape(sh + (-1,)),
                           "u_amplitude": r["u_amplitude"].reshape(sh + (-1,)), "E_c": r["E_c"].reshape(sh + (-1,)),
                           "t_end": r["t_end"].reshape(sh), "nfev": r["nfev"].reshape(sh)},
                          sample_failures(r.failures, lambda i: f"{terms}/{regime}/delta={delta:g}/sample={s0 + i}"))

    def prepare_finalize(self, cfg: RobustnessConfig) -> None:
        # The readings' peak search is compiled: loading it, numba's first use in the runner's
        # process, took 0.39 s at the end of a Monte Carlo on two cores.
        rd.local_maxima(np.zeros((1, 3)))

    def finalize(self, ds: xr.Dataset, cfg: RobustnessConfig) -> xr.Dataset:
        ds["REF"] = ds["reference_A_abs"].max("site", skipna=True).assign_attrs(
            long_name="max |A| without uncertainty")
        shape = ds["status"].shape
        # The named rule set first (the default "literal" is the first variant), then the variants.
        chosen = rd.rule_set(cfg.rules)
        setup_of = rd.RULE_SET_SETUPS[cfg.rules]
        if cfg.rules != "literal" and setup_of != cfg.setup(setup_of.terms):
            warnings.warn(f"rule set {cfg.rules!r} was fitted under {setup_of.label()}, this run is "
                          f"{cfg.setup(setup_of.terms).label()}", UserWarning, stacklevel=2)
        variants = dict(VARIANT_READINGS)
        if cfg.rules not in variants:
            variants = {cfg.rules: chosen, **variants}
        names = list(variants)
        soliton = np.zeros((len(names),) + shape, bool)
        A = ds["A_abs"].values
        status = ds["status"].values
        site = ds["impurity_site"].values
        for idx in np.ndindex(shape[:3]):
            it, ir = idx[0], idx[1]
            soliton[(slice(None),) + idx] = rd.score_many(A[idx], status[idx], ds["reference_A_abs"].values[it, ir],
                                                          ds["clean_A_abs"].values[it, ir], int(site[it, ir]),
                                                          list(variants.values()))
        # max|A| and the literal second-peak ratio per sample (analysis/localization.py).
        conv = status == int(Status.CONVERGED)
        REFs = np.broadcast_to(ds["REF"].values[:, :, None, None], shape)
        peak, ratio = (x.reshape(shape) for x in peak_ratios(A.reshape(-1, A.shape[-1]), REFs.reshape(-1),
                                                             RULE_VARIANTS["literal"]))
        ds = ds.assign_coords(rule=np.array(names))
        ds["soliton"] = (("rule",) + ds["status"].dims, soliton,
                         {"long_name": "soliton preserved (converged, peak in band, second peak ratio)"})
        ds["peak"] = (ds["status"].dims, peak, {"long_name": "max_n |A_n|"})
        ds["peak_ratio"] = (ds["status"].dims, ratio, {"long_name": "second-highest / highest peak of |A_n|"})
        n = ds.sizes["sample"]
        k = soliton.sum(axis=-1)
        lo, hi = clopper_pearson_many(k, n)
        dims = ("rule", "terms", "regime", "delta")
        ds["accepted"] = (dims, k, {"long_name": "samples classified as solitons"})
        ds["acceptance_rate"] = (dims, k / n, {"long_name": "acceptance rate", "units": "1"})
        ds["acceptance_ci_low"] = (dims, lo, {"long_name": "Clopper-Pearson 95 % lower bound"})
        ds["acceptance_ci_high"] = (dims, hi, {"long_name": "Clopper-Pearson 95 % upper bound"})
        ds["converged_fraction"] = (("terms", "regime", "delta"), conv.mean(axis=-1),
                                    {"long_name": "fraction of samples that met the steady-state criterion", "units": "1"})
        # Mean / SD profiles and RSD over the accepted samples (the named rule set).
        accepted = ds["soliton"].sel(rule=cfg.rules, drop=True)
        for name, src in (("u", ds["u_amplitude"]), ("a", 2.0 * ds["A_abs"])):
            x = src.where(accepted)
            with warnings.catch_warnings():
                # A cell without accepted samples (or with one) has no mean (no SD): NaN, as stored.
                warnings.filterwarnings("ignore", "Mean of empty slice", RuntimeWarning)
                warnings.filterwarnings("ignore", "Degrees of freedom <= 0", RuntimeWarning)
                mean = x.mean("sample", skipna=True)
                sd = x.std("sample", ddof=1, skipna=True)
            ds[f"mean_{name}"] = mean.assign_attrs(long_name=f"mean {name} amplitude over accepted samples")
            ds[f"sd_{name}"] = sd.assign_attrs(long_name=f"SD of the {name} amplitude over accepted samples")
            ds[f"rsd_{name}"] = (mean.dims, rsd(np.moveaxis(x.values, 3, 0), axis=0),
                                 {"long_name": f"RSD of the {name} amplitude"})
        if cfg.readings:
            ds = readings_step(ds, cfg)
        return ds


def _impurity_site(chain: Chain) -> int:
    return int(chain.disordered_site)


def readings_step(ds: xr.Dataset, cfg: RobustnessConfig,
                  readings: list[rd.Reading] | None = None) -> xr.Dataset:
    """Issue 13's readings step (reads the store, solves nothing): every reading of
    :func:`analysis.readings.enumerate_readings` scored on the stored samples of each terms.

    Adds ``reading_accepted`` (reading, terms, regime, delta), ``reading_rate`` (%),
    ``reading_ci_low`` / ``reading_ci_high`` (%, Clopper-Pearson 95 %), ``reading_distance``
    (reading, terms; RMS in percentage points over the paper's eight numbers, NaN without both
    regimes and the paper's four deltas) and ``reading_distance_regime`` (reading, terms, regime),
    with a ``reading`` coordinate of labels, ``reading_name`` (the rule-set name, or "") and the
    readings' fields as ``reading_<field>`` coordinates (:func:`stored_readings`).
    """
    readings = rd.enumerate_readings() if readings is None else list(readings)
    names = {v: k for k, v in rd.RULE_SETS.items()}
    # Every named rule set is scored too, so the table always shows them (the literal one first of all).
    for rset in rd.RULE_SETS.values():
        if rset not in readings:
            readings.append(rset)
    R, T, G, D = len(readings), ds.sizes["terms"], ds.sizes["regime"], ds.sizes["delta"]
    acc = np.zeros((R, T, G, D), np.int64)
    rate, lo, hi = (np.full((R, T, G, D), np.nan) for _ in range(3))
    dist = np.full((R, T), np.nan)
    dist_reg = np.full((R, T, G), np.nan)
    # the arrays once: each ``ds.x.values`` builds a DataArray, and read inside the loops below
    # they took 0.05-0.06 s of a Monte Carlo's 0.28 s finalize
    site, A, status = ds["impurity_site"].values, ds["A_abs"].values, ds["status"].values
    reference, clean = ds["reference_A_abs"].values, ds["clean_A_abs"].values
    regimes, deltas = [str(r) for r in ds.regime.values], ds.delta.values
    for it, terms in enumerate(ds.terms.values):
        data = {regime: {"A": A[it, ig], "status": status[it, ig], "reference": reference[it, ig],
                         "impurity_free": clean[it, ig], "impurity_site": int(site[it, ig]), "deltas": deltas}
                for ig, regime in enumerate(regimes)}
        scored = rd.score_store(data, readings, setup=cfg.setup(str(terms)).label(), names=names)
        for k, s in enumerate(scored):
            dist[k, it] = s.distance
            for ig, regime in enumerate(regimes):
                dist_reg[k, it, ig] = s.distance_regime.get(regime, np.nan)
                for idl, dl in enumerate(deltas):
                    acc[k, it, ig, idl] = s.accepted[regime][float(dl)]
                    rate[k, it, ig, idl] = s.rates[regime][float(dl)]
                    lo[k, it, ig, idl], hi[k, it, ig, idl] = s.ci[regime][float(dl)]
    labels = np.array([r.label() for r in readings])
    coords: dict[str, Any] = {"reading": labels,
                              "reading_name": ("reading", np.array([names.get(r, "") for r in readings]))}
    # Each reading's fields as coordinates (the runner keeps no Dataset attributes of finalize).
    for f in READING_FIELDS:
        if f == "band":
            coords["reading_band_low"] = ("reading", np.array([r.band[0] for r in readings]))
            coords["reading_band_high"] = ("reading", np.array([r.band[1] for r in readings]))
        else:
            coords[f"reading_{f}"] = ("reading", np.array([getattr(r, f) for r in readings]))
    ds = ds.assign_coords(coords)
    dims = ("reading", "terms", "regime", "delta")
    ds["reading_accepted"] = (dims, acc, {"long_name": "samples accepted under each reading"})
    ds["reading_rate"] = (dims, rate, {"long_name": "acceptance rate under each reading", "units": "%"})
    ds["reading_ci_low"] = (dims, lo, {"long_name": "Clopper-Pearson 95 % lower bound", "units": "%"})
    ds["reading_ci_high"] = (dims, hi, {"long_name": "Clopper-Pearson 95 % upper bound", "units": "%"})
    ds["reading_distance"] = (("reading", "terms"), dist,
                              {"long_name": "RMS distance to Table tab:acceptance_rates (8 cells)", "units": "pp"})
    ds["reading_distance_regime"] = (("reading", "terms", "regime"), dist_reg,
                                     {"long_name": "RMS distance to the paper's column of a regime", "units": "pp"})
    return ds


READING_FIELDS = tuple(f.name for f in dataclasses.fields(rd.Reading))


def stored_readings(ds: xr.Dataset) -> list[rd.Reading]:
    """The readings of a stored readings step, rebuilt from their ``reading_*`` coordinates."""
    out = []
    for k in range(ds.sizes["reading"]):
        kw: dict[str, Any] = {}
        for f in READING_FIELDS:
            if f == "band":
                kw[f] = (float(ds["reading_band_low"].values[k]), float(ds["reading_band_high"].values[k]))
            else:
                v = ds[f"reading_{f}"].values[k]
                kw[f] = v.item() if hasattr(v, "item") else v
                kw[f] = str(kw[f]) if isinstance(kw[f], str) else kw[f]
        out.append(rd.Reading(**kw))
    return out


def scored_readings(ds: xr.Dataset, terms: str | None = None) -> list[rd.ScoredReading]:
    """The stored readings step as :class:`analysis.readings.ScoredReading` rows (no re-scoring),
    for one ``terms`` (default the first stored)."""
    if "reading_accepted" not in ds:
        raise ParameterError([("readings", "this robustness store has no readings step (run it with readings = true)")])
    cfg = json.loads(ds.attrs.get("config", "{}"))
    t = str(ds.terms.values[0]) if terms is None else terms
    it = [str(x) for x in ds.terms.values].index(t)
    readings = stored_readings(ds)
    setup = rd.SampleSetup(stiffness_law=cfg.get("stiffness_law", "total"),
                           perturbed=tuple(cfg.get("perturbed", rd.PERTURBED)), start=cfg.get("start", "rest"),
                           terms=t, model=cfg.get("model", "order2")).label()
    n = ds.sizes["sample"]
    regimes = [str(r) for r in ds.regime.values]
    deltas = [float(d) for d in ds.delta.values]
    out = []
    for k, reading in enumerate(readings):
        sel = {"reading": k, "terms": it}
        acc = ds["reading_accepted"][sel].values
        out.append(rd.ScoredReading(
            setup, reading,
            accepted={r: {d: int(acc[ig, idl]) for idl, d in enumerate(deltas)} for ig, r in enumerate(regimes)},
            samples={r: dict.fromkeys(deltas, n) for r in regimes},
            rates={r: {d: float(ds["reading_rate"][sel].values[ig, idl]) for idl, d in enumerate(deltas)}
                   for ig, r in enumerate(regimes)},
            ci={r: {d: (float(ds["reading_ci_low"][sel].values[ig, idl]), float(ds["reading_ci_high"][sel].values[ig, idl]))
                    for idl, d in enumerate(deltas)} for ig, r in enumerate(regimes)},
            distance=float(ds["reading_distance"][sel].values),
            distance_regime={r: float(v) for r, v in zip(regimes, ds["reading_distance_regime"][sel].values, strict=True)
                             if np.isfinite(v)},
            name=str(ds["reading_name"].values[k])))
    return out


def readings_tables(ds: xr.Dataset, top: int = 10) -> dict[str, str]:
    """The readings tables of a finalized robustness store, per stored terms: file name -> text.

    ``robustness-readings[-TERMS].csv``: every reading, sorted by the joint distance;
    ``robustness-readings[-TERMS].md``: the ``top`` closest jointly, to hardening and to softening,
    each with the named rule sets, beside the paper's numbers. The suffix is left out for the first terms.
    """
    out: dict[str, str] = {}
    paper = "; ".join(f"{r} " + " / ".join(f"{v:g}" for v in by.values()) for r, by in rd.PAPER_ACCEPTANCE.items())
    for i, t in enumerate(str(x) for x in ds.terms.values):
        scored = scored_readings(ds, t)
        suffix = "" if i == 0 else f"-{t}"
        out[f"robustness-readings{suffix}.csv"] = rd.csv_text(rd.table_rows(scored, top=None))
        parts = [f"Readings of Table \"tab:acceptance_rates\" ({ds.sizes['sample']} samples per delta, setup "
                 f"{scored[0].setup}); the paper: {paper} (%). Rates in %, 95 % Clopper-Pearson intervals; "
                 "RMS in percentage points; named rule sets in bold."]
        always = tuple(rd.RULE_SETS)
        for key, title in ((None, "closest jointly"), ("hardening", "closest to the hardening column"),
                           ("softening", "closest to the softening column")):
            rows = [paper_row()] + rd.table_rows(scored, top=top, key=key, always=always)
            parts.append(f"\n### {title}\n\n" + rd.markdown(rows))
        parts.append("\n### cell by cell\n\n" + reproduced_cells(ds, t))
        out[f"robustness-readings{suffix}.md"] = "\n".join(parts) + "\n"
    return out


def reproduced_cells(ds: xr.Dataset, terms: str) -> str:
    """Which cells of the paper's table are reproduced within Monte Carlo error, and by how many
    readings: a cell counts as reproduced by a reading when the paper's value lies inside that
    reading's 95 % Clopper-Pearson interval; otherwise the nearest rate is shown (Markdown)."""
    rate = ds.reading_rate.sel(terms=terms)
    lo, hi = ds.reading_ci_low.sel(terms=terms), ds.reading_ci_high.sel(terms=terms)
    labels = [str(x) for x in ds.reading.values]
    lines = ["| regime | delta (%) | paper (%) | readings whose interval holds it | nearest reading, rate (%) |",
             "|---|---|---|---|---|"]
    for regime, by in rd.PAPER_ACCEPTANCE.items():
        if regime not in [str(r) for r in ds.regime.values]:
            continue
        for delta, value in by.items():
            if not np.any(np.isclose(ds.delta.values, delta)):
                continue
            d = float(ds.delta.values[np.argmin(np.abs(ds.delta.values - delta))])
            r = rate.sel(regime=regime, delta=d).values
            inside = (lo.sel(regime=regime, delta=d).values <= value) & (value <= hi.sel(regime=regime, delta=d).values)
            k = int(np.nanargmin(np.abs(r - value)))
            lines.append(f"| {regime} | {100 * d:g} | {value:g} | {int(inside.sum())} of {len(labels)} | "
                         f"{labels[k].replace('|', '/')}: {r[k]:.1f} |")
    return "\n".join(lines)


def paper_row() -> dict[str, Any]:
    """The paper's Table "tab:acceptance_rates" as a first row of the readings tables (its
    intervals as k / 1000 samples)."""
    row: dict[str, Any] = {"rank": "-", "name": "", "setup": "the paper", "reading": "Table tab:acceptance_rates",
                           "distance": 0.0, "distance_hardening": 0.0, "distance_softening": 0.0}
    for r, by in rd.PAPER_ACCEPTANCE.items():
        for dl, v in by.items():
            lo, hi = clopper_pearson(round(v * rd.PAPER_SAMPLES / 100), rd.PAPER_SAMPLES)
            row[f"{r[0]}{100 * dl:g}"] = v
            row[f"{r[0]}{100 * dl:g}_ci"] = f"[{100 * lo:.1f}, {100 * hi:.1f}]"
    return row
