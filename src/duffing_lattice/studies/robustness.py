"""Monte Carlo robustness (Figs. "PerturbedHardening", "PerturbedSoftening", Table
"tab:acceptance_rates").

Eq. "incertezas": rho(n) = rho_nominal + delta rho_nominal U(n), U uniform on [-1, 1], drawn
independently per site for the damping zeta_n, the linear stiffness (natural frequency, acting
through mu(n)) and the forcing K_n, all at once. delta is read as a relative variation
(model notes). Each sample draws from ``SeedSequence(seed, spawn_key=(regime, delta, sample))``;
the same draws serve both order-2 variants (``terms``), so they are compared pairwise.

Stored raw per sample: status, |A_n|, u amplitude (Eq. "solu_1DOF"), E_c, end time, nfev.
``finalize`` derives everything else from those: REF (the nominal maximum |A|), the soliton
classification with the paper's rules (analysis/localization.py) and with the open variants,
acceptance rates with Clopper-Pearson 95 % intervals, mean / SD profiles over the accepted samples
and their RSD.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import xarray as xr

from ..analysis.localization import SolitonRule, classify_soliton
from ..analysis.statistics import clopper_pearson, rsd
from ..params import Chain
from .base import STATUS_ATTRS, STATUS_CODES, Study, Task, Var, chunks, register, sample_rng
from .common import REGIMES, regime_chain, solve_many

RULE_VARIANTS = {
    "literal": SolitonRule(),
    "ends_are_peaks": SolitonRule(ends_are_peaks=True),
    "subtract_reference": SolitonRule(subtract_reference=True),
    "prominence_0.05": SolitonRule(prominence=0.05),
}


def perturbed_chain(nominal: Chain, delta: float, rng: np.random.Generator, stiffness_law: str = "total") -> Chain:
    """One sample of Eq. "incertezas" applied to damping, stiffness and forcing at once.

    ``stiffness_law="total"``: k_n = k_nominal(n) (1 + delta U) with k_nominal/m = omega0^2 + f(n), so
    mu(n) -> mu(n) + delta U (1/eps + mu(n)). ``"disorder"``: only the disorder function varies,
    f(n) -> f(n) (1 + delta U).
    """
    N = nominal.N
    U_zeta, U_k, U_F = rng.uniform(-1.0, 1.0, (3, N))
    zeta = nominal.zeta_eps * (1.0 + delta * U_zeta)
    if stiffness_law == "total":
        mu = nominal.mu + delta * U_k * (1.0 / nominal.eps + nominal.mu)
    else:
        mu = nominal.mu * (1.0 + delta * U_k)
    K = nominal.K * (1.0 + delta * U_F)
    return nominal.replace(zeta_eps=zeta, mu=mu, K=K)


@register
class Robustness(Study):
    name = "robustness"
    title = "Monte Carlo robustness of the soliton to parameter uncertainty (Eq. incertezas)"
    defaults: dict[str, Any] = {
        "regimes": ["hardening", "softening"],
        "Theta_hardening": 0.336,
        "Theta_softening": 0.312,
        "deltas": [0.01, 0.025, 0.05, 0.10],
        "samples": 1000,
        "seed": 20261214,
        "model": "order2",
        "terms": ["derived", "paper"],
        "stiffness_law": "total",
        "t_max_periods": 500.0,
        "chunk": 250,
        "case": {},
        "backend": "fast",
    }
    quick = {"samples": 12, "chunk": 6, "terms": ["derived"]}

    def check(self, cfg):
        p = []
        if cfg["samples"] < 1:
            p.append(("samples", f"must be >= 1, got {cfg['samples']}"))
        if not cfg["deltas"] or any((not isinstance(d, (int, float))) or d < 0 for d in cfg["deltas"]):
            p.append(("deltas", f"must be a non-empty list of numbers >= 0, got {cfg['deltas']}"))
        bad = [r for r in cfg["regimes"] if r not in REGIMES]
        if bad or not cfg["regimes"]:
            p.append(("regimes", f"must be a non-empty subset of {REGIMES}, got {cfg['regimes']}"))
        if not cfg["terms"] or any(t not in ("derived", "paper") for t in cfg["terms"]):
            p.append(("terms", f"must be a non-empty subset of ['derived', 'paper'], got {cfg['terms']}"))
        if cfg["stiffness_law"] not in ("total", "disorder"):
            p.append(("stiffness_law", f"must be 'total' or 'disorder', got {cfg['stiffness_law']!r}"))
        if cfg["chunk"] < 1:
            p.append(("chunk", f"must be >= 1, got {cfg['chunk']}"))
        if cfg["model"] not in ("order1", "order2"):
            p.append(("model", f"must be 'order1' or 'order2', got {cfg['model']!r}"))
        return p

    def nominal(self, cfg, regime: str) -> Chain:
        return regime_chain(regime, cfg["case"], Theta=cfg[f"Theta_{regime}"])

    def layout(self, cfg):
        N = self.nominal(cfg, cfg["regimes"][0]).N
        coords = {"terms": np.array(cfg["terms"]), "regime": np.array(cfg["regimes"]),
                  "delta": np.array(cfg["deltas"], dtype=float), "sample": np.arange(cfg["samples"]),
                  "site": np.arange(N)}
        d = ("terms", "regime", "delta", "sample")
        variables = {
            "status": Var(d, np.int8, STATUS_ATTRS),
            "A_abs": Var(d + ("site",), np.float64, {"long_name": "|A_n| at the end of the run", "units": "1"}),
            "u_amplitude": Var(d + ("site",), np.float64, {"long_name": "reconstructed max_t |u_n|", "units": "1"}),
            "E_c": Var(d + ("site",), np.float64, {"long_name": "kinetic energy over one period (Eq. E_c)", "units": "1"}),
            "t_end": Var(d, np.float64, {"long_name": "time reached", "units": "1 (t = omega0 t_f)"}),
            "nfev": Var(d, np.int64, {"long_name": "right-hand-side evaluations"}),
        }
        return coords, variables

    def tasks(self, cfg):
        out = []
        i = 0
        for it, _ in enumerate(cfg["terms"]):
            for ir, _ in enumerate(cfg["regimes"]):
                for idl, _ in enumerate(cfg["deltas"]):
                    for s0, s1 in chunks(cfg["samples"], cfg["chunk"]):
                        out.append(Task(i, {"terms": (it, it + 1), "regime": (ir, ir + 1), "delta": (idl, idl + 1),
                                            "sample": (s0, s1)}, {}))
                        i += 1
        return out

    def compute(self, cfg, task: Task):
        it, ir, idl = task.region["terms"][0], task.region["regime"][0], task.region["delta"][0]
        regime = cfg["regimes"][ir]
        nominal = self.nominal(cfg, regime)
        delta = cfg["deltas"][idl]
        s0, s1 = task.region["sample"]
        # The regime and delta indices come from the config order, not the task split.
        chains = [perturbed_chain(nominal, delta, sample_rng(cfg["seed"], REGIMES.index(regime), idl, s),
                                  cfg["stiffness_law"]) for s in range(s0, s1)]
        t_max = cfg["t_max_periods"] * 2 * np.pi / nominal.Theta
        r = solve_many(chains, model=cfg["model"], terms=cfg["terms"][it], t_max=t_max, backend=cfg["backend"])
        sh = (1, 1, 1, s1 - s0)
        return {"status": r["status"].reshape(sh), "A_abs": np.abs(r["A"]).reshape(sh + (-1,)),
                "u_amplitude": r["u_amplitude"].reshape(sh + (-1,)), "E_c": r["E_c"].reshape(sh + (-1,)),
                "t_end": r["t_end"].reshape(sh), "nfev": r["nfev"].reshape(sh)}

    def finalize(self, ds: xr.Dataset, cfg) -> xr.Dataset:
        terms, regimes = list(ds.terms.values), list(ds.regime.values)
        N = ds.sizes["site"]
        ref_A = np.full((len(terms), len(regimes), N), np.nan)
        ref_u = np.full_like(ref_A, np.nan)
        clean_A = np.full_like(ref_A, np.nan)
        ref_status = np.full((len(terms), len(regimes)), -1, np.int8)
        for it, t in enumerate(terms):
            for ir, reg in enumerate(regimes):
                nom = self.nominal(cfg, str(reg))
                # The nominal chain (REF) and the impurity-free one (the paper's "reference pattern").
                r = solve_many([nom, nom.replace(mu=0.0)], model=cfg["model"], terms=str(t),
                               t_max=cfg["t_max_periods"] * 2 * np.pi / nom.Theta, backend=cfg["backend"])
                ref_A[it, ir] = np.abs(r["A"][0])
                ref_u[it, ir] = r["u_amplitude"][0]
                ref_status[it, ir] = r["status"][0]
                clean_A[it, ir] = np.abs(r["A"][1])
        ds["reference_A_abs"] = (("terms", "regime", "site"), ref_A, {"long_name": "|A_n| without uncertainty"})
        ds["reference_u_amplitude"] = (("terms", "regime", "site"), ref_u,
                                       {"long_name": "u amplitude without uncertainty"})
        ds["reference_status"] = (("terms", "regime"), ref_status, STATUS_ATTRS)
        ds["clean_A_abs"] = (("terms", "regime", "site"), clean_A,
                             {"long_name": "|A_n| of the impurity-free chain (reference pattern)"})
        ds["REF"] = (("terms", "regime"), np.nanmax(ref_A, axis=-1), {"long_name": "max |A| without uncertainty"})
        shape = ds["status"].shape
        variants = list(RULE_VARIANTS)
        soliton = np.zeros((len(variants),) + shape, bool)
        peak = np.full(shape, np.nan)
        ratio = np.full(shape, np.nan)
        A = ds["A_abs"].values
        conv = ds["status"].values == STATUS_CODES["converged"]
        for idx in np.ndindex(shape):
            REF = ds["REF"].values[idx[0], idx[1]]
            ref = clean_A[idx[0], idx[1]]
            for iv, v in enumerate(variants):
                c = classify_soliton(A[idx], bool(conv[idx]), REF, RULE_VARIANTS[v], reference=ref)
                soliton[(iv,) + idx] = c.soliton
                if iv == 0:
                    peak[idx], ratio[idx] = c.peak, c.ratio
        ds = ds.assign_coords(rule=np.array(variants))
        ds["soliton"] = (("rule",) + ds["status"].dims, soliton,
                         {"long_name": "soliton preserved (converged, peak in band, second peak ratio)"})
        ds["peak"] = (ds["status"].dims, peak, {"long_name": "max_n |A_n|"})
        ds["peak_ratio"] = (ds["status"].dims, ratio, {"long_name": "second-highest / highest peak of |A_n|"})
        n = ds.sizes["sample"]
        k = soliton.sum(axis=-1)
        lo = np.vectorize(lambda kk: clopper_pearson(int(kk), n)[0])(k)
        hi = np.vectorize(lambda kk: clopper_pearson(int(kk), n)[1])(k)
        dims = ("rule", "terms", "regime", "delta")
        ds["accepted"] = (dims, k, {"long_name": "samples classified as solitons"})
        ds["acceptance_rate"] = (dims, k / n, {"long_name": "acceptance rate", "units": "1"})
        ds["acceptance_ci_low"] = (dims, lo, {"long_name": "Clopper-Pearson 95 % lower bound"})
        ds["acceptance_ci_high"] = (dims, hi, {"long_name": "Clopper-Pearson 95 % upper bound"})
        ds["converged_fraction"] = (("terms", "regime", "delta"), conv.mean(axis=-1),
                                    {"long_name": "fraction of samples that met the steady-state criterion", "units": "1"})
        # Mean / SD profiles and RSD over the accepted samples (literal rule).
        acc = soliton[0][..., None]
        for name, src in (("u", ds["u_amplitude"].values), ("a", 2.0 * A)):
            x = np.where(acc, src, np.nan)
            ok = np.isfinite(x)
            cnt = ok.sum(axis=3)
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = np.where(ok, x, 0.0).sum(axis=3) / cnt
                dev = np.where(ok, x - mean[:, :, :, None, :], 0.0)
                sd = np.where(cnt > 1, np.sqrt((dev**2).sum(axis=3) / (cnt - 1)), np.nan)
            pd = ("terms", "regime", "delta", "site")
            ds[f"mean_{name}"] = (pd, mean, {"long_name": f"mean {name} amplitude over accepted samples"})
            ds[f"sd_{name}"] = (pd, sd, {"long_name": f"SD of the {name} amplitude over accepted samples"})
            ds[f"rsd_{name}"] = (pd, rsd(np.moveaxis(x, 3, 0), axis=0), {"long_name": f"RSD of the {name} amplitude"})
        return ds
