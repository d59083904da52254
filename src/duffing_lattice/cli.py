"""Command line: ``duffing-lattice simulate | steady | ...``.

Invalid input (``ParameterError``), an unusable store (``StoreError``) and an unreachable
execution back end (``ExecutorError``) end with a one-line ``error: ...`` on stderr and exit
code 2, never a traceback.
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
import sys
import warnings
from pathlib import Path
from typing import Annotated, Any, Callable, Optional, TypeVar

import numpy as np
import numpy.typing as npt
import typer

from .analysis.localization import localization_ratio
from .cases import CASE_DEFAULTS, PRESETS, case_to_chain, merge_case, preset_case
from .config import deep_merge, load_toml, parse_sets, show_key
from .defaults import SAMPLES_PER_PERIOD
from .errors import ExecutorError, SolverError, StoreError
from .params import Chain, ParameterError, close_match

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Standing solitons in damped, disordered Duffing chains under superharmonic resonance.")

#: The amplitude models' history is kept over the whole run (periods x samples x 2N numbers,
#: 330 MB for the paper's 41 sites at 1000 samples); their envelope varies on the slow time
#: eps t, which this many samples per forcing period resolve.
AMPLITUDE_SAMPLES_PER_PERIOD = (4, 20)

#: The errors the CLI reports as one line and exit code 2 (input or environment, not a bug).
USER_ERRORS = (ParameterError, StoreError, ExecutorError)

F = TypeVar("F", bound=Callable[..., Any])


#: An error line is at most this long (a 20 kB value is not echoed whole).
MAX_ERROR_CHARS = 1000


def _printable(text: str) -> str:
    """Terminal control characters (ANSI escapes in a key) shown escaped, never interpreted."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _fail(msg: str) -> None:
    line = _printable(msg)
    if len(line) > MAX_ERROR_CHARS:
        line = line[:MAX_ERROR_CHARS - 30] + f"... ({len(line)} characters)"
    typer.echo(f"error: {line}", err=True)
    raise typer.Exit(2)


def load_case(preset: str | None, config: Path | None, sets: list[str] | None) -> dict[str, Any]:
    """Preset, then config file, then --set overrides; every bad key reported at once.

    Each layer is merged on the one below it: a key of a pair of alternatives (``f0`` /
    ``omega0``, ``Theta`` / ``Omega``) clears the other from the layers below, and both in one
    layer are an error.
    """
    cfg: dict[str, Any] = load_toml(config) if config else {}
    file_preset = cfg.pop("preset", None)
    name = preset or file_preset or "paper-hardening"
    sets_ = parse_sets(sets or [])
    unknown = [(show_key(k), "unknown case parameter" + close_match(k, CASE_DEFAULTS))
               for layer in (cfg, sets_) for k in layer if k not in CASE_DEFAULTS]
    problems: list[tuple[str, str]] = []
    case: dict[str, Any] = {}
    try:
        case = preset_case(name)
        for layer in (cfg, sets_):
            case = merge_case(case, {k: v for k, v in layer.items() if k in CASE_DEFAULTS})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # the error says what is wrong
            case_to_chain(case)
    except ParameterError as exc:
        problems = exc.problems
    if unknown or problems:
        raise ParameterError(unknown + problems)
    case["preset"] = name
    return case


def check_output_dir(path: Path, option: str = "--out") -> None:
    """Refuse, before any compute, an output folder that cannot be written: an existing file, a
    path under a file, or a folder (or its nearest existing parent) without write permission."""
    if path.exists() and not path.is_dir():
        raise ParameterError([(option, f"{path} exists and is not a directory")])
    check_writable_parent(path, option)


def check_writable_parent(path: Path, option: str) -> None:
    """The nearest existing folder at or above ``path`` must be a writable directory."""
    p = path if path.is_dir() else path.parent
    while not p.exists():
        p = p.parent
    if not p.is_dir():
        raise ParameterError([(option, f"{path} is under {p}, which is a file, not a directory")])
    if not os.access(p, os.W_OK | os.X_OK):
        raise ParameterError([(option, f"{p} is not writable (permission denied)")])


def check_output_file(path: Path, option: str) -> None:
    """Refuse an output file path that is a directory or cannot be created."""
    if path.is_dir():
        raise ParameterError([(option, f"{path} is a directory; give a file name")])
    check_writable_parent(path, option)


def _physical_memory() -> int:
    try:
        return int(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):    # not POSIX: a conservative 8 GiB
        return 8 << 30


def check_memory(nbytes: float, what: str, option: str) -> None:
    """Refuse a run whose stored samples alone would take more than half of this machine's memory."""
    limit = _physical_memory() // 2
    if not math.isfinite(nbytes) or nbytes > limit:
        raise ParameterError([(option, f"{what} would need about {nbytes / 2**30:.3g} GiB of memory, more than "
                                       f"half of this machine's {limit * 2 / 2**30:.3g} GiB; ask for fewer")])


def _finite_json(x: Any) -> Any:
    """NaN and infinities as JSON null (``json.dumps`` would print the invalid ``NaN``)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite_json(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite_json(v) for v in x]
    return x


def _echo_json(payload: dict[str, Any]) -> None:
    typer.echo(json.dumps(_finite_json(payload), allow_nan=False))


def _chain(case: dict[str, Any]) -> Chain:
    c = dict(case)
    c.pop("preset", None)
    return case_to_chain(c)


def _summary(values: npt.ArrayLike, chain: Chain, label: str) -> str:
    """One line per profile: the impurity site (``Chain.disordered_site``), bulk and ends."""
    v = np.asarray(values, dtype=float)
    centre = chain.disordered_site
    bulk = float(np.median(v))
    return (f"{label}: centre (site {centre}) {v[centre]:.5g}, bulk median {bulk:.5g}, "
            f"ends {v[0]:.5g} / {v[-1]:.5g}, localization ratio max/median {localization_ratio(v):.3g}")


def _amplitude_keys(A: npt.NDArray[np.complex128], chain: Chain, terms: str = "derived") -> dict[str, Any]:
    from .equations import reconstruct
    coeffs = reconstruct.harmonics(A, chain, order=1, terms=terms)
    return {"A_abs": np.abs(A).tolist(), "u_amplitude": reconstruct.amplitude(coeffs, chain.Theta).tolist(),
            "E_c": reconstruct.kinetic_energy(A, chain, terms).tolist()}


def amplitude_samples(requested: int | None) -> tuple[int, str | None]:
    """Samples per period for an amplitude model's history, and a note when the request was clamped."""
    lo, hi = AMPLITUDE_SAMPLES_PER_PERIOD
    if requested is None:
        return hi, None
    used = max(lo, min(int(requested), hi))
    if used == requested:
        return used, None
    return used, (f"note: --samples-per-period {requested} -> {used} for an amplitude model "
                  f"(its history is stored over the whole run; allowed {lo}..{hi})")


def _guard(fn: F) -> F:
    """Turn input and environment errors into exit code 2 with one line."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except USER_ERRORS as exc:
            _fail(str(exc))
        except OSError as exc:          # a full disk, a folder removed under us: the environment
            where = f" ({exc.filename})" if exc.filename else ""
            _fail(f"{exc.strerror or exc}{where}; a study's partial store is kept: rerun with --resume "
                  "once the cause is fixed")
    return wrapper  # type: ignore[return-value]


PresetOpt = typer.Option(None, "--preset", help=f"named case: {', '.join(PRESETS)}")
ConfigOpt = typer.Option(None, "--config", help="TOML file of case parameters")
SetOpt = typer.Option(None, "--set", help="override a case parameter, key=value (TOML literal); repeatable")


@app.command()
@_guard
def simulate(
    preset: Optional[str] = PresetOpt,
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
    model: str = typer.Option("lattice", "--model", help="lattice, order1 or order2"),
    method: str = typer.Option("DOP853", "--method"),
    rtol: float = typer.Option(1e-6, "--rtol"),
    atol: float = typer.Option(1e-8, "--atol"),
    periods: float = typer.Option(500, "--periods"),
    discard: Optional[float] = typer.Option(None, "--discard", help="lattice: periods discarded before the window (default min(200, periods/2); must be < periods)"),
    samples_per_period: Optional[int] = typer.Option(
        None, "--samples-per-period",
        help=f"stored samples per forcing period: lattice, in the retained window (default {SAMPLES_PER_PERIOD}); "
             f"amplitude models, over the whole run, default and at most {AMPLITUDE_SAMPLES_PER_PERIOD[1]} "
             f"(at least {AMPLITUDE_SAMPLES_PER_PERIOD[0]}; a note says when a request is clamped)"),
    terms: str = typer.Option("derived", "--terms", help="derived (complete, default) or paper (as printed)"),
    out: Annotated[Optional[Path], typer.Option("--out", help="write DIR/simulate.zarr")] = None,
    as_json: bool = typer.Option(False, "--json", metavar="", help="print one JSON object"),
) -> None:
    """Integrate one model of one case from rest (the paper's protocol by default)."""
    from .solvers.run import MODELS, simulate as run_simulate
    if model not in MODELS:
        raise ParameterError([("model", f"unknown model {model!r}; use one of {MODELS}" + close_match(model, MODELS))])
    case = load_case(preset, config, set_)
    chain = _chain(case)
    if out is not None:
        check_output_dir(out)
    if discard is None:
        discard = min(200.0, periods / 2) if isinstance(periods, (int, float)) and periods > 0 else 0.0
    if model == "lattice":
        spp = SAMPLES_PER_PERIOD if samples_per_period is None else samples_per_period
        if math.isfinite(periods) and math.isfinite(discard) and periods > discard:
            # The retained window is sampled (u and v, N sites) and reduced to harmonics.
            check_memory(max(periods - discard, 0) * float(spp) * 2 * chain.N * 8 * 2,
                         f"--periods {periods:g} --discard {discard:g} at {spp} samples per period",
                         "--periods" if samples_per_period is None else "--samples-per-period")
    else:
        spp, note = amplitude_samples(samples_per_period)
        if note:
            typer.echo(note, err=True)
        if math.isfinite(periods) and periods > 0:
            # The whole history is kept: periods x samples x N complex amplitudes (and the time axis).
            check_memory(periods * spp * (chain.N * 16 + 16) * 2, f"--periods {periods:g} of the {model} history",
                         "--periods")
    res = run_simulate(chain, model, method=method, rtol=rtol, atol=atol, periods=periods,
                       discard=discard if model == "lattice" else 0.0, samples_per_period=spp, terms=terms)
    payload: dict[str, Any] = {"model": model, "status": str(res.status), "nfev": res.nfev, "wall_s": res.wall_s,
                               "t_end": res.t_end}
    if model == "lattice":
        payload.update(max_abs_u=np.asarray(res.max_abs_u).tolist(),
                       harmonic_Theta_abs=np.abs(res.harmonics[1]).tolist(),
                       harmonic_3Theta_abs=np.abs(res.harmonics[3]).tolist(),
                       periodicity_residual=res.periodicity_residual)
    else:
        A = res.A_end
        if A is None:        # an amplitude model always ends with a state; a guard for the type checker
            raise SolverError(f"{model} returned no final amplitude", res.status)
        payload.update(_amplitude_keys(A, chain, terms))
    if out is not None:
        from .store import result_dataset, write_zarr
        if model == "lattice":
            ds = result_dataset(res, {"case": case, "model": model})
        else:
            from .solvers.run import SteadyState
            ds = result_dataset(SteadyState.from_simulation(res), {"case": case, "model": model})
        path = write_zarr(ds, out / "simulate.zarr")
        payload["store"] = str(path)
    _report(payload, chain, as_json)


@app.command()
@_guard
def steady(
    preset: Optional[str] = PresetOpt,
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
    model: str = typer.Option("order2", "--model", help="order1 or order2"),
    A0: str = typer.Option("rest", "--A0", help="rest (lattice at rest) or zero"),
    t_max: Optional[float] = typer.Option(None, "--t-max", help="default 500 forcing periods"),
    method: str = typer.Option("DOP853", "--method"),
    rtol: float = typer.Option(1e-6, "--rtol"),
    atol: float = typer.Option(1e-8, "--atol"),
    terms: str = typer.Option("derived", "--terms", help="derived (complete, default) or paper (as printed)"),
    out: Annotated[Optional[Path], typer.Option("--out", help="write DIR/steady.zarr")] = None,
    as_json: bool = typer.Option(False, "--json", metavar=""),
) -> None:
    """Integrate an amplitude equation to the paper's steady-state criterion."""
    from .solvers.run import steady_state
    case = load_case(preset, config, set_)
    chain = _chain(case)
    if out is not None:
        check_output_dir(out)
    res = steady_state(chain, model, A0=A0, t_max=t_max, method=method, rtol=rtol, atol=atol, terms=terms)
    payload = {"model": model, "status": str(res.status), "nfev": res.nfev, "wall_s": res.wall_s, "t_end": res.t_end,
               "A_abs": res.A_abs.tolist(), "u_amplitude": res.u_amplitude.tolist(), "E_c": res.E_c.tolist()}
    if out is not None:
        from .store import result_dataset, write_zarr
        payload["store"] = str(write_zarr(result_dataset(res, {"case": case, "model": model}), out / "steady.zarr"))
    _report(payload, chain, as_json)


def _report(payload: dict[str, Any], chain: Chain, as_json: bool) -> None:
    if as_json:
        _echo_json(payload)
        return
    typer.echo(f"{payload['model']}: {chain!r}")
    typer.echo(f"status {payload['status']}, t_end {payload['t_end']:.6g}, nfev {payload['nfev']}, "
               f"wall {payload['wall_s']:.2f} s")
    if "max_abs_u" in payload:
        typer.echo(_summary(np.array(payload["max_abs_u"]), chain, "max|u_n|"))
        typer.echo(_summary(np.array(payload["harmonic_3Theta_abs"]) / 2, chain, "|u_n at 3 Theta| / 2"))
    if "A_abs" in payload:
        typer.echo(_summary(np.array(payload["A_abs"]), chain, "|A_n|"))
        typer.echo(_summary(np.array(payload["u_amplitude"]), chain, "u amplitude"))
    if "store" in payload:
        typer.echo(f"results: {payload['store']}")


@app.command()
@_guard
def demo(out: Annotated[Path, typer.Option("--out", help="folder for the result stores")] = Path("results")) -> None:
    """Both paper presets: lattice from rest (paper protocol) and the order-1 / order-2 steady states."""
    from .solvers.run import simulate as run_simulate, steady_state
    from .store import result_dataset, write_zarr
    check_output_dir(out)
    written = []
    for name in ("paper-hardening", "paper-softening"):
        case = preset_case(name)
        chain = case_to_chain(case)
        typer.echo(f"== {name}: {chain!r}")
        lat = run_simulate(chain, "lattice")
        written.append(write_zarr(result_dataset(lat, {"case": case, "model": "lattice"}),
                                  out / f"{name}-lattice.zarr"))
        typer.echo(f"lattice ({lat.status}, {lat.wall_s:.1f} s)")
        typer.echo("  " + _summary(np.asarray(lat.max_abs_u), chain, "max|u_n|"))
        typer.echo("  " + _summary(np.abs(lat.harmonics[3]) / 2, chain, "|u_n at 3 Theta|/2"))
        for model in ("order1", "order2"):
            ss = steady_state(chain, model)
            written.append(write_zarr(result_dataset(ss, {"case": case, "model": model}),
                                      out / f"{name}-{model}.zarr"))
            typer.echo(f"{model} ({ss.status} at t = {ss.t_end:.0f}, {ss.wall_s:.2f} s)")
            typer.echo("  " + _summary(ss.A_abs, chain, "|A_n|"))
            typer.echo("  " + _summary(ss.u_amplitude, chain, "u amplitude"))
    typer.echo(f"results: {len(written)} Zarr stores in {out.resolve()}/")


@app.command()
@_guard
def derive(
    order: int = typer.Option(2, "--order", help="1 or 2"),
    check: bool = typer.Option(True, "--check/--no-check", metavar="", help="compare with the hand-coded equations"),
    alpha: int = typer.Option(2, "--alpha", help="coupling order of the symbolic chain"),
    latex: Annotated[Optional[Path], typer.Option("--latex", help="write the derived terms as LaTeX")] = None,
    write: bool = typer.Option(False, "--write", metavar="", help="regenerate every generated module (derive/codegen.py)"),
) -> None:
    """Multiple-scales derivation (SymPy): verdict table against the paper's printed terms."""
    if order not in (1, 2):
        raise ParameterError([("--order", f"must be 1 or 2, got {order}")])
    if alpha < 1 or alpha > 3:
        raise ParameterError([("--alpha", f"must be 1, 2 or 3, got {alpha}")])
    if latex is not None:
        check_output_file(latex, "--latex")
    from .derive import check as ck, engine as en
    if write:
        from .derive import codegen
        for path in codegen.write_all():
            typer.echo(f"wrote {path}")
    if check:
        rows = ck.check_terms(order=order, alpha=alpha)
        typer.echo(ck.format_table(rows))
        for r in rows:
            if r.verdict == "differs" and "total" not in r.term:
                typer.echo(f"\n{r.term}\n  derived: {r.derived}\n  printed: {r.printed}")
        n_diff = sum(r.verdict == "differs" for r in rows)
        typer.echo(f"\n{len(rows)} terms checked, {n_diff} differ from the paper")
    if latex is not None:
        import sympy as sp
        from .atomic import write_text
        d = en.derivation(alpha)
        parts = [f"% duffing-lattice derive, alpha = {alpha}", "\\begin{align*}",
                 f"G_1 &= {sp.latex(d.G1_bond)} \\\\", f"G_2 &= {sp.latex(d.G2_bond)}", "\\end{align*}"]
        typer.echo(f"LaTeX: {write_text(latex, chr(10).join(parts) + chr(10))}")


def _study_overrides(config: Path | None, sets: list[str] | None) -> dict[str, Any]:
    """Config file, then --set, merged table by table (``--set case.N=21`` keeps the file's [case])."""
    cfg: dict[str, Any] = load_toml(config) if config else {}
    return deep_merge(cfg, parse_sets(sets or []))


#: A Dask scheduler address: a comm scheme, a host and a port.
SCHEDULER_ADDRESS = re.compile(r"^(tcp|tls|ws|wss|ucx|inproc)://[^\s/:]+(:\d{1,5})?/?$")


def check_scheduler(address: str) -> None:
    """Refuse a malformed ``--scheduler`` before any connection is tried."""
    if not address.strip():
        raise ParameterError([("--scheduler", "is empty; give tcp://HOST:PORT (default port 8786)")])
    if address.startswith(("http://", "https://")):
        raise ParameterError([("--scheduler", f"{address!r} is a web address (the dashboard, port 8787); the "
                                              "scheduler is tcp://HOST:8786")])
    if not SCHEDULER_ADDRESS.match(address):
        raise ParameterError([("--scheduler", f"expected tcp://HOST:PORT, got {address!r}")])


def _executor(executor: str | None, workers: int | None, scheduler: str | None, dask_local: int | None) -> Any:
    """The executor the options ask for; contradictory options are an error, not a silent choice."""
    from .execution import make_executor
    problems = []
    if scheduler is not None and dask_local is not None:
        problems.append(("--scheduler/--dask-local", "give one: a running scheduler or a local cluster"))
    dask_opts = [o for o, v in (("--scheduler", scheduler), ("--dask-local", dask_local)) if v is not None]
    if executor is not None and executor != "dask" and dask_opts:
        problems.append(("--executor", f"{executor} conflicts with {' and '.join(dask_opts)} (Dask options); "
                                       "drop one"))
    if dask_local is not None and dask_local < 1:
        problems.append(("--dask-local", f"must be an integer >= 1, got {dask_local}"))
    if workers is not None and workers < 1:
        problems.append(("--workers", f"must be an integer >= 1, got {workers}"))
    if scheduler is not None:
        try:
            check_scheduler(scheduler)
        except ParameterError as exc:
            problems += exc.problems
    if problems:
        raise ParameterError(problems)
    if executor == "dask" or dask_opts:
        return make_executor("dask", workers=workers, scheduler=scheduler, local_workers=dask_local)
    return make_executor(executor or "processes", workers)


def run_one_study(name: str, overrides: dict[str, Any], *, quick: bool, out: Path, resume: bool,
                  executor: Any, quiet: bool, force_resume: bool = False) -> dict[str, Any]:
    """Run a study with a progress bar, then its figures and tables from the stored data."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    from . import plots, report
    from .execution import run_study
    from .studies.base import get_study
    from .store import open_zarr
    study = get_study(name)
    note = functools.partial(typer.echo, err=True)
    if quiet:
        run = run_study(name, overrides, quick=quick, out=out, executor=executor, resume=resume,
                        force_resume=force_resume, notify=note)
    else:
        with Progress(TextColumn(f"[bold]{name}"), BarColumn(), MofNCompleteColumn(),
                      TextColumn("{task.fields[rate]}"), TimeElapsedColumn(), TextColumn("ETA"),
                      TimeRemainingColumn(), transient=False) as bar:
            tid = bar.add_task(name, total=None, rate="")
            first: dict[str, float] = {}   # time and count of the first report (a resumed run starts > 0)

            def progress(done: int, total: int | None) -> None:
                import time as _t
                if not first:
                    first.update(t=_t.perf_counter(), done=done)
                el = _t.perf_counter() - first["t"]
                rate = f"{(done - first['done']) / el:.2f} tasks/s" if el > 0 and done > first["done"] else ""
                bar.update(tid, completed=done, total=total, rate=rate)

            run = run_study(name, overrides, quick=quick, out=out, executor=executor, resume=resume, progress=progress,
                            force_resume=force_resume, notify=note)
    stored = open_zarr(run.path)
    figs = plots.figures(stored, out)
    tables = report.write_tables(stored, out)
    if not quiet:
        ran = f"{run.tasks_run} run now" if run.tasks_run != run.tasks_total else "all run now"
        typer.echo(f"{name}: {run.tasks_total} tasks ({ran}), {run.wall_s:.1f} s; store {run.path}")
        for f in figs + tables:
            typer.echo(f"  {f}")
        typer.echo(headline(stored, tables))
    return {"name": name, "title": study.title, "caption": study.caption(stored), "figures": figs, "tables": tables,
            "wall_s": run.wall_s, "compute_s": run.compute_s, "statuses": report.status_counts(stored),
            "attrs": dict(stored.attrs)}


def headline(stored: Any, tables: list[Path]) -> str:
    """What a study ends by printing: its main table as report.write_tables wrote it (robustness:
    the acceptance table; validation: the RMSE table), else the counts of each status."""
    from . import report
    for key in ("acceptance", "rmse"):
        for t in tables:
            if key in t.name and t.suffix == ".md":
                try:
                    return t.read_text(encoding="utf-8").rstrip()
                except OSError:
                    break
    counts = report.status_counts(stored)
    return "statuses: " + (", ".join(f"{k} {v}" for k, v in counts.items()) or "none")


ExecOpt = typer.Option(None, "--executor", help="serial, processes (the default) or dask")
WorkersOpt = typer.Option(None, "--workers", help="worker processes (default: all cores)")
SchedOpt = typer.Option(None, "--scheduler", help="dask: address of a running scheduler, tcp://HOST:PORT")
DaskLocalOpt = typer.Option(None, "--dask-local", help="dask: start a LocalCluster of N workers")
ForceResumeOpt = typer.Option(False, "--force-resume", metavar="",
                              help="resume a partial store made by another code version (mixes their results)")


def _study_names() -> str:
    from .studies import STUDIES
    return ", ".join(STUDIES)


@app.command()
@_guard
def study(
    name: str = typer.Argument(..., help="the study: " + _study_names()),
    config: Annotated[Optional[Path], typer.Option("--config", help="TOML file of study settings")] = None,
    set_: Annotated[Optional[list[str]], typer.Option("--set", help="override a setting, key=value (TOML literal)")] = None,
    quick: bool = typer.Option(False, "--quick", metavar="", help="the coarse version used by reproduce --quick"),
    out: Annotated[Path, typer.Option("--out")] = Path("results"),
    resume: bool = typer.Option(False, "--resume", metavar="",
                                help="continue an interrupted run (a finished one is reused)"),
    executor: Optional[str] = ExecOpt, workers: Optional[int] = WorkersOpt,
    scheduler: Optional[str] = SchedOpt, dask_local: Optional[int] = DaskLocalOpt,
    quiet: bool = typer.Option(False, "--quiet", metavar=""),
    force_resume: bool = ForceResumeOpt,
    rules: Optional[str] = typer.Option(None, "--rules", help="robustness: the named rule set that classifies the "
                                        "samples (literal, paper-hardening-fit, paper-softening-fit, paper-fit)"),
) -> None:
    """Run one study of the paper: DIR/NAME.zarr, its figures and tables."""
    from .studies.base import get_study
    overrides = _study_overrides(config, set_)
    if rules is not None:
        overrides["rules"] = rules
    study_ = get_study(name)
    cfg = study_.config(overrides, quick=quick)      # a bad setting never starts a pool or a cluster
    check_study_size(study_, cfg)
    check_output_dir(out)
    ex = _executor(executor, workers, scheduler, dask_local)
    try:
        run_one_study(name, overrides, quick=quick, out=out, resume=resume or force_resume, executor=ex, quiet=quiet,
                      force_resume=force_resume)
    finally:
        ex.close()


def check_study_size(study_: Any, cfg: Any) -> None:
    """Refuse a study whose store would not fit in memory (it is allocated, then finalized, here)."""
    coords, variables = study_.layout(cfg)
    nbytes = 0.0
    for var in variables.values():
        n = 1.0
        for d in var.dims:
            n *= len(coords[d])
        nbytes += n * np.dtype(var.dtype).itemsize
    check_memory(2 * nbytes, f"the {study_.name} store ({len(variables)} variables)", "--set")


@app.command()
@_guard
def reproduce(
    quick: bool = typer.Option(False, "--quick", metavar="", help="coarse grids, few samples (minutes)"),
    out: Annotated[Path, typer.Option("--out")] = Path("results"),
    resume: bool = typer.Option(False, "--resume", metavar="", help="reuse finished studies, continue interrupted ones"),
    executor: Optional[str] = ExecOpt, workers: Optional[int] = WorkersOpt,
    scheduler: Optional[str] = SchedOpt, dask_local: Optional[int] = DaskLocalOpt,
    quiet: bool = typer.Option(False, "--quiet", metavar=""),
    force_resume: bool = ForceResumeOpt,
) -> None:
    """Every study of the paper, then DIR/report.md and DIR/report.html."""
    import time as _t

    from . import report
    from .studies import STUDIES
    t0 = _t.perf_counter()
    entries = []
    check_output_dir(out)
    ex = _executor(executor, workers, scheduler, dask_local)
    try:
        for name in STUDIES:
            entries.append(run_one_study(name, {}, quick=quick, out=out, resume=resume or force_resume, executor=ex,
                                         quiet=quiet, force_resume=force_resume))
    finally:
        ex.close()
    paths = report.write_report(entries, out)
    typer.echo(f"reproduce{' --quick' if quick else ''}: {len(entries)} studies in {_t.perf_counter() - t0:.0f} s; "
               f"report: {paths[0].resolve()} and {paths[1].name}")


@app.command("continue")
@_guard
def continue_(
    preset: Optional[str] = PresetOpt,
    config: Optional[Path] = ConfigOpt,
    set_: Optional[list[str]] = SetOpt,
    param: str = typer.Option("Theta", "--param", help="Theta, mu, K, zeta_eps, chi_l, chi_nl or eps"),
    start: float = typer.Option(..., "--from", help="start value of the parameter"),
    stop: float = typer.Option(..., "--to", help="end value of the parameter"),
    model: str = typer.Option("order2", "--model"),
    method: str = typer.Option("arclength", "--method", help="arclength or natural"),
    max_points: int = typer.Option(2000, "--max-points"),
    terms: str = typer.Option("derived", "--terms"),
    param2: Optional[str] = typer.Option(None, "--param2", help="continue each fold and Hopf point in (PARAM, "
                                         "PARAM2): mu (at the impurity), K, zeta_eps, chi_l, chi_nl or eps"),
    param2_range: Optional[tuple[float, float]] = typer.Option(None, "--param2-range", help="LO HI of PARAM2"),
    out: Annotated[Optional[Path], typer.Option("--out", help="write DIR/continue.zarr and DIR/continue.png")] = None,
    as_json: bool = typer.Option(False, "--json", metavar="", help="print one JSON object"),
) -> None:
    """Trace a branch of steady states (stable and unstable) with folds and Hopf points; with
    --model lattice the periodic orbits of the full lattice (shooting, Floquet multipliers, folds,
    period doubling, Neimark-Sacker); with --param2 the two-parameter fold / Hopf curves."""
    import xarray as xr

    from .solvers.continuation import continuation
    bad = [(opt, f"must be a finite number, got {v!r}") for opt, v in (("--from", start), ("--to", stop))
           if not math.isfinite(v)]
    if bad:
        raise ParameterError(bad)
    case = load_case(preset, config, set_)
    chain = _chain(case)
    if out is not None:
        check_output_dir(out)
    if (param2 is None) != (param2_range is None):
        raise ParameterError([("param2", "--param2 and --param2-range LO HI go together")])
    if model == "lattice":
        if param != "Theta" or param2 is not None:
            raise ParameterError([("model", "the lattice is continued in Theta only (--param Theta, no --param2)")])
        _continue_lattice(chain.replace(Theta=start), case, start, stop, max_points=max_points, out=out,
                          as_json=as_json)
        return
    if param2 is not None and param2_range is not None:
        _continue_two_parameter(chain.replace(Theta=start) if param == "Theta" else chain, case, param, param2,
                                start, stop, param2_range, model=model, terms=terms, max_points=max_points, out=out,
                                as_json=as_json)
        return
    try:
        if param == "Theta":
            chain = chain.replace(Theta=start)
        if as_json or not sys.stderr.isatty():
            br = continuation(chain, param, start, stop, model=model, method=method, max_points=max_points,
                              terms=terms)
        else:
            from rich.console import Console
            with Console(stderr=True).status(f"continuation in {param}: {start:g} -> {stop:g} "
                                             f"(at most {max_points} points)"):
                br = continuation(chain, param, start, stop, model=model, method=method, max_points=max_points,
                                  terms=terms)
    except ParameterError as exc:
        # The start value is the user's --from, not the chain's field of that name.
        raise ParameterError([("--from" if name == param else name, msg) for name, msg in exc.problems]) from None
    site = chain.disordered_site
    specials: list[dict[str, Any]] = []
    for point in sorted(br.special_points, key=lambda q: q.param):
        lo, hi = min(point.interval), max(point.interval)
        A = np.asarray(point.A)
        specials.append({"kind": str(point.kind), "param": point.param, "interval": [lo, hi], "width": hi - lo,
                         "max_abs_A": float(np.max(np.abs(A))) if A.size else None,
                         "abs_A_site": float(abs(A[site])) if A.size else None})
    payload = {"status": str(br.status), "message": br.message, "points": int(len(br.p)), "wall_s": br.wall_s,
               "param": param, "p": np.asarray(br.p).tolist(), "max_abs_A": np.asarray(br.max_abs_A).tolist(),
               "n_unstable": np.asarray(br.n_unstable).tolist(), "special_points": specials}
    if out is not None:
        from .store import provenance, write_zarr
        ds = xr.Dataset({k: (("point",), np.asarray(getattr(br, k)), {"long_name": k})
                         for k in ("p", "max_abs_A", "u_amplitude", "E_c", "n_unstable", "iterations")})
        ds.attrs.update(provenance({"case": case, "param": param, "from": start, "to": stop, "model": model,
                                    "method": method}, special_points=specials, status=str(br.status)))
        payload["store"] = str(write_zarr(ds, out / "continue.zarr"))
        payload["figure"] = str(_branch_figure(br, specials, param, out / "continue.png"))
    if as_json:
        _echo_json(payload)
        return
    typer.echo(f"{param}: {start} -> {stop}, {len(br.p)} points, {br.status} ({br.message}), {br.wall_s:.2f} s")
    if specials:
        typer.echo(f"  {'kind':6s} {param:>14s} {'max|A|':>10s} {'|A| site ' + str(site):>12s}  bracket")
    for sp in specials:
        lo, hi = sp["interval"]
        bracket = _bracket(lo, hi)
        amp = (f"{sp['max_abs_A']:10.5g} {sp['abs_A_site']:12.5g}" if sp["max_abs_A"] is not None
               else f"{'-':>10s} {'-':>12s}")
        typer.echo(f"  {sp['kind']:6s} {sp['param']:14.10g} {amp}  {bracket}")
    for key in ("store", "figure"):
        if key in payload:
            typer.echo(f"{'results' if key == 'store' else 'figure'}: {payload[key]}")


def _bracket(lo: float, hi: float) -> str:
    """A special point's bracket: ``[lo, hi]`` with digits enough to tell the ends apart, and its
    width; a bracket too narrow for that (or empty) is shown by its width alone."""
    width = hi - lo
    if hi > lo:
        for digits in range(10, 18):
            a, b = f"{lo:.{digits}g}", f"{hi:.{digits}g}"
            if a != b:
                return f"[{a}, {b}] (width {width:.2g})"
    return f"width {width:.2g}"


def _branch_figure(br: Any, specials: list[dict[str, Any]], param: str, path: Path) -> Path:
    """max|A| along the branch, stable solid and unstable dashed, special points marked."""
    from matplotlib.figure import Figure

    from .atomic import atomic_output
    p = np.asarray(br.p, dtype=float)
    a = np.asarray(br.max_abs_A, dtype=float)
    unstable = np.asarray(br.n_unstable) > 0
    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(p, np.where(unstable, np.nan, a), "-", color="C0", label="stable")
    ax.plot(p, np.where(unstable, a, np.nan), "--", color="C3", label="unstable")
    for i, kind in enumerate(sorted({sp["kind"] for sp in specials})):
        pts = [sp for sp in specials if sp["kind"] == kind and sp["max_abs_A"] is not None]
        ax.plot([sp["param"] for sp in pts], [sp["max_abs_A"] for sp in pts], "o", ms=5, color=f"C{i + 4}",
                label=kind)
    ax.set_xlabel(param)
    ax.set_ylabel("max |A_n|")
    ax.legend(fontsize="small")
    with atomic_output(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=120)
    return path


#: Units of the case keys, in the paper's units (``cases.py``).
CASE_UNITS = {"N": "sites", "f0": "Hz", "omega0": "rad/s", "zeta": "damping ratio", "beta": "N/(kg m^3)",
              "sign": "+1 hardening, -1 softening", "eps": "1", "alpha": "neighbours coupled",
              "C_l1": "fraction of omega0^2", "C_l": "fractions of omega0^2, k = 1..alpha",
              "C_nl1": "fraction of beta", "C_nl": "fractions of beta, k = 1..alpha", "coupling_law": "",
              "disorder": "fraction of omega0^2", "disorder_site": "site index",
              "f": "fractions of omega0^2 per site", "F": "m/s^2", "Theta": "Omega/omega0", "Omega": "rad/s",
              "boundary": ""}
#: Keys that are fractions: shown as --set takes them, with the percentage after the unit (shown as
#: a percentage alone, 2.5 for 0.025, they read as the value to give).
PERCENT_KEYS = ("C_l1", "C_l", "C_nl1", "C_nl", "disorder", "f")


def _show_value(key: str, value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(f"{float(v):g}" for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _show_unit(key: str, value: Any) -> str:
    unit = CASE_UNITS.get(key, "")
    if key in PERCENT_KEYS and value is not None:
        values = value if isinstance(value, (list, tuple)) else [value]
        unit += " (" + ", ".join(f"{100 * float(v):g}" for v in values) + " %)"
    return unit


@app.command("compile")
def compile_() -> None:
    """Compile the integrator and every model's kernel now (once per install; later runs load them
    from numba's on-disk cache). `make demo` and `make test` run it when they install."""
    from .solvers.batched import precompile

    seconds = precompile()
    typer.echo(f"kernels ready ({seconds:.1f} s); later runs load them from numba's cache")


@app.command()
def presets(
    show: Annotated[Optional[str], typer.Option("--show", help="every resolved value of one preset, with units")] = None,
) -> None:
    """List the named cases, or show one (--show NAME) resolved, with units and its chain."""
    if show is None:
        for name, over in PRESETS.items():
            typer.echo(f"{name}: {over}")
        return
    try:
        case = preset_case(show)
        chain = case_to_chain(case)
    except ParameterError as exc:
        _fail(str(exc))
        return
    site = chain.disordered_site
    case = dict(case)
    if case["disorder_site"] is None:
        case["disorder_site"] = site
    typer.echo(f"{show}:")
    for key, value in case.items():
        typer.echo(f"  {key:14s} {_show_value(key, value):>18s}  {_show_unit(key, value)}")
    typer.echo(f"  dimensionless: {chain!r}")


def _version(value: bool) -> None:
    if value:
        from .provenance import git_revision, version
        typer.echo(f"duffing-lattice {version()} (git {git_revision()})")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", metavar="", callback=_version, is_eager=True,
                                 help="print the version and git revision, and exit"),
) -> None:
    """Standing solitons in damped, disordered Duffing chains under superharmonic resonance."""


def _continue_lattice(chain: Chain, case: dict[str, Any], start: float, stop: float, *, max_points: int,
                      out: Path | None, as_json: bool) -> None:
    """``continue --model lattice``: periodic orbits of the full lattice by shooting (issue 15)."""
    import xarray as xr

    from .solvers.lattice_continuation import lattice_branch
    lb = lattice_branch(chain, start, stop, max_points=max_points)
    lspecial: list[dict[str, Any]] = [{"kind": s.kind, "param": s.param, "interval": [min(s.interval), max(s.interval)],
                 "multiplier": [s.multiplier.real, s.multiplier.imag]} for s in lb.special_points]
    payload: dict[str, Any] = {"model": "lattice", "status": str(lb.status), "message": lb.message,
                               "points": len(lb), "wall_s": lb.wall_s, "param": "Theta", "p": lb.Theta.tolist(),
                               "amplitude3_impurity": lb.amplitude3.tolist(), "n_unstable": lb.n_unstable.tolist(),
                               "special_points": lspecial}
    if out is not None:
        from .store import provenance, write_zarr
        ds = xr.Dataset({"p": (("point",), lb.Theta, {"long_name": "Theta"}),
                         "amplitude3": (("point",), lb.amplitude3, {"long_name": "|u at 3 Theta| at the impurity"}),
                         "n_unstable": (("point",), lb.n_unstable,
                                        {"long_name": "Floquet multipliers outside the unit circle"}),
                         "residual": (("point",), lb.residual, {"long_name": "shooting residual"})})
        ds.attrs.update(provenance({"case": case, "param": "Theta", "from": start, "to": stop, "model": "lattice"},
                                   special_points=lspecial, status=str(lb.status)))
        payload["store"] = str(write_zarr(ds, out / "continue.zarr"))
    if as_json:
        _echo_json(payload)
        return
    typer.echo(f"lattice, Theta: {start} -> {stop}, {len(lb)} orbits, {lb.status} ({lb.message}), {lb.wall_s:.2f} s")
    for sp in lspecial:
        typer.echo(f"  {sp['kind']:13s} Theta = {sp['param']:.10g}  in [{sp['interval'][0]:.10g}, {sp['interval'][1]:.10g}]")
    if "store" in payload:
        typer.echo(f"results: {payload['store']}")


def _continue_two_parameter(chain: Chain, case: dict[str, Any], param: str, param2: str, start: float, stop: float,
                            bounds2: tuple[float, float], *, model: str, terms: str, max_points: int,
                            out: Path | None, as_json: bool) -> None:
    """``continue --param2 NAME --param2-range LO HI``: fold and Hopf curves in two parameters (issue 15)."""
    import xarray as xr

    from .solvers.bifurcation import two_parameter_curves
    curves = two_parameter_curves(chain, param, param2, start, stop, bounds2=bounds2, model=model, terms=terms,
                                  max_points=max_points)
    payload: dict[str, Any] = {"param": param, "param2": param2, "curves": [
        {"kind": c.kind, "status": str(c.status), "message": c.message, "p": c.p1.tolist(), "p2": c.p2.tolist(),
         "max_abs_A": c.max_abs_A.tolist()} for c in curves]}
    if out is not None:
        from .store import provenance, write_zarr
        L = max((len(c.p1) for c in curves), default=0)

        def pad(x: Any) -> Any:
            return np.concatenate([np.asarray(x, float), np.full(L - len(x), np.nan)])
        ds = xr.Dataset({"p": (("curve", "point"), np.array([pad(c.p1) for c in curves]).reshape(len(curves), L)),
                         "p2": (("curve", "point"), np.array([pad(c.p2) for c in curves]).reshape(len(curves), L))},
                        coords={"kind": (("curve",), np.array([c.kind for c in curves], dtype=str))})
        ds.attrs.update(provenance({"case": case, "param": param, "param2": param2, "from": start, "to": stop,
                                    "param2_range": list(bounds2), "model": model}))
        payload["store"] = str(write_zarr(ds, out / "continue.zarr"))
    if as_json:
        _echo_json(payload)
        return
    typer.echo(f"{len(curves)} two-parameter curves in ({param}, {param2})")
    for c in curves:
        typer.echo(f"  {c.kind}: {len(c.p1)} points, {param} {np.nanmin(c.p1):.6g}..{np.nanmax(c.p1):.6g}, "
                   f"{param2} {np.nanmin(c.p2):.6g}..{np.nanmax(c.p2):.6g}, {c.status} ({c.message})")
    if "store" in payload:
        typer.echo(f"results: {payload['store']}")


def main() -> None:
    try:
        app()
    except USER_ERRORS as exc:  # raised outside a command body
        typer.echo(f"error: {exc}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
