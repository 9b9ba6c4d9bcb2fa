"""docs/results.md and docs/figures/*.png from the numbers bench/reproduce.py measured (its
``data`` dict). Only formatting and plotting here; every number comes from the run."""

from __future__ import annotations

import math
from pathlib import Path

READING_TEXT = {
    "uniform": "uniform in ±10 mm (σ = 5.77 mm)",
    "gauss3sigma": "Gaussian, ±10 mm = 3σ (σ = 3.33 mm)",
    "gauss": "Gaussian, σ = 10 mm",
}
METRIC_TEXT = {
    "normal": "angle between fitted and true normal",
    "paper": "the paper's Eθ = θn − θp (θn folded at 0)",
    "signed": "signed angle in the plane of the tilt",
}
COARSE = (0.0, 10.0, 20.0, 30.0)


def _f(v, nd=3):
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    return f"{v:.{nd}f}"


def _pm(v, se, nd=2, never=False):
    if never:
        return "> 30 (never reached)"
    if v is None:
        return "—"
    if se is None:
        return f"{v:.{nd}f}"
    return f"{v:.{nd}f} ± {se:.{nd}f}"


def _never(data, geometry, noise, metric, step, et, coarse_only=False, method="pca"):
    """True if |Eθ| + σθ stays below ET over every computed θp (then θref is only the end of
    the grid)."""
    cs = _cells(data, geometry=geometry, noise=noise, metric=metric, method=method, step_deg=step)
    if coarse_only:
        cs = [c for c in cs if c["tilt_deg"] in COARSE]
    return bool(cs) and all(c["max_deg"] < et for c in cs)


def _cells(data, **want):
    out = []
    for c in data["results"]["cells"]:
        if all(c[k] == v for k, v in want.items()):
            out.append(c)
    return out


def _cell(data, **want):
    got = _cells(data, **want)
    return got[0] if got else None


def _proto_cells(data, **want):
    return [c for c in data["prototype"]["cells"] if all(c[k] == v for k, v in want.items())]


def _curve(rows):
    rows = sorted(rows, key=lambda c: c["tilt_deg"])
    return [c["tilt_deg"] for c in rows], [c["max_deg"] for c in rows]


def _theta(data, **want):
    for r in data["results"]["theta_ref"]:
        if all(r[k] == v for k, v in want.items()):
            return r["theta_ref_deg"]
    return None


def _proto_theta_text(data, variant, method, step, grid, metric="paper", et=1.5):
    cs = _proto_cells(data, variant=variant, metric=metric, method=method, step_deg=step)
    if grid == "paper":
        cs = [c for c in cs if c["tilt_deg"] in COARSE]
    if cs and all(c["max_deg"] < et for c in cs):
        return "> 30"
    return _f(
        _proto_theta(
            data, variant=variant, metric=metric, method=method, step_deg=step, grid=grid
        ),
        2,
    )


def _proto_theta(data, **want):
    for r in data["prototype"]["theta_ref"]:
        if all(r[k] == v for k, v in want.items()):
            return r["theta_ref_deg"]
    return None


# ---------------------------------------------------------------------------------------------
# Figures


def write_figures(data, outdir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir.mkdir(parents=True, exist_ok=True)
    paper = data["paper"]
    files = []
    colors = {"uniform": "C0", "gauss3sigma": "C1", "gauss": "C2"}

    # 1. The simulation's curves (Fig. 3, Fig. 5) in every reading and metric.
    fig, axes = plt.subplots(2, 3, figsize=(13, 7.5), sharex=True)
    for i, step in enumerate((30.0, 180.0)):
        for j, metric in enumerate(("normal", "paper", "signed")):
            ax = axes[i, j]
            for noise, col in colors.items():
                t, e = _curve(
                    _cells(
                        data,
                        geometry="paper",
                        noise=noise,
                        metric=metric,
                        method="pca",
                        step_deg=step,
                    )
                )
                ax.plot(t, e, "-o", ms=3, color=col, label=noise)
            ax.axhline(paper["sim_et_deg"], color="k", ls="--", lw=0.8, label="ET = 0.04°")
            tr = paper["sim_theta_ref"][str(step)]
            ax.plot([tr], [paper["sim_et_deg"]], "k*", ms=12, label="paper's θref at ET")
            ax.annotate(
                f"{tr}°",
                (tr, paper["sim_et_deg"]),
                textcoords="offset points",
                xytext=(6, 6),
                fontsize=8,
            )
            if step == 180.0:
                ax.plot(
                    [30.0],
                    [paper["sim_worst_aligned_deg"] - 3.0],
                    "kX",
                    ms=10,
                    label="paper's |Eθ| + σθ at θp = 30° (Sec. 3)",
                )
            ax.set_yscale("log")
            ax.set_title(f"Δθw = {step:g}°, {metric}")
            ax.grid(True, which="both", alpha=0.3)
            if i == 1:
                ax.set_xlabel("θp [°]")
            if j == 0:
                ax.set_ylabel("|Eθ| + σθ [°]")
    # One legend for all six panels, below them, so that no mark of the paper is hidden (the
    # bottom row's axes carry every label: the readings, ET, θref and the θp = 30° mark).
    handles, labels = axes[1, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.suptitle(
        "Paper's simulation (d = 115 mm, 800 mm, full turn), PCA: three noise readings "
        "× three metrics, paper's numbers as black marks"
    )
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    files.append(_save(fig, outdir / "sim_fig3_fig5.png"))

    # 2. Table 3: Eθ and σθ against Δθw (paper's metric) per reading.
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
    steps = sorted({c["step_deg"] for c in _cells(data, geometry="paper", method="pca")})
    for j, noise in enumerate(colors):
        for i, key in enumerate(("mean_deg", "sd_deg")):
            ax = axes[i, j]
            for tilt in COARSE:
                ys = [
                    _cell(
                        data,
                        geometry="paper",
                        noise=noise,
                        metric="paper",
                        method="pca",
                        step_deg=s,
                        tilt_deg=tilt,
                    )[key]
                    for s in steps
                ]
                ax.plot(steps, ys, "-o", ms=3, label=f"θp = {tilt:g}°")
            ax.set_title(f"{noise}: {'Eθ' if key == 'mean_deg' else 'σθ'} (θn − θp)")
            ax.grid(True, alpha=0.3)
            if i == 1:
                ax.set_xlabel("Δθw [°]")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Table 3 (paper's simulation, PCA): mean and spread of θn − θp against Δθw")
    fig.tight_layout()
    files.append(_save(fig, outdir / "sim_table3.png"))

    # 3. What each real-LRF effect does on the prototype.
    proto = data["prototype"]
    curve180 = {float(k): v for k, v in proto["paper_curve_180"].items()}
    fig, axes = plt.subplots(2, 2, figsize=(12, 8.5), sharex=True)
    for i, step in enumerate((30.0, 180.0)):
        for j, metric in enumerate(("paper", "normal")):
            ax = axes[i, j]
            for k, v in enumerate(proto["variants"]):
                t, e = _curve(
                    _proto_cells(
                        data, variant=v["name"], metric=metric, method="pca", step_deg=step
                    )
                )
                ax.plot(
                    t, e, "-o" if k < 10 else "--o", ms=3, color=f"C{k % 10}", label=v["label"]
                )
            ax.axhline(paper["proto_et_deg"], color="k", ls="--", lw=0.8)
            if step == 180.0:
                ax.plot(
                    list(curve180),
                    list(curve180.values()),
                    "k*-",
                    ms=10,
                    lw=0.8,
                    label="paper (Table 4, from the text)",
                )
            else:
                ax.plot(
                    [paper["proto_theta_ref"]["('pca', 30.0)"]],
                    [paper["proto_et_deg"]],
                    "k*",
                    ms=12,
                    label="paper θref 7.21° at ET 1.5°",
                )
            ax.set_title(f"prototype, Δθw = {step:g}°, metric {metric}")
            ax.grid(True, alpha=0.3)
            if i == 1:
                ax.set_xlabel("θp [°]")
            if j == 0:
                ax.set_ylabel("|Eθ| + σθ [°]")
    axes[0, 0].legend(fontsize=6.5)
    fig.suptitle(
        "Prototype (d = 68.7 mm, 580 mm, 0–300°), Gaussian σ = 10 mm plus one effect each"
    )
    fig.tight_layout()
    files.append(_save(fig, outdir / "prototype_effects.png"))

    # 4. The fitted model against the paper's Fig. 7 / Fig. 8.
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    aligned = [a for a in data["aligned"] if a["variant"] == "model"]
    for ax, step in zip(axes, (30.0, 180.0), strict=True):
        t, e = _curve(
            _proto_cells(data, variant="model", metric="paper", method="pca", step_deg=step)
        )
        ax.plot(t, e, "-o", ms=3, label=f"model: {proto['model']}")
        tn, en = _curve(
            _proto_cells(data, variant="plain", metric="paper", method="pca", step_deg=step)
        )
        ax.plot(tn, en, ":", color="grey", label="plain Gaussian σ = 10 mm")
        ax.axhline(paper["proto_et_deg"], color="k", ls="--", lw=0.8, label="ET = 1.5°")
        if step == 180.0:
            ax.plot(list(curve180), list(curve180.values()), "k*", ms=10, label="paper")
            ax.plot(
                paper["proto_aligned_180"],
                paper["proto_aligned_err_180"],
                "ks",
                mfc="none",
                label="paper ①②③",
            )
        else:
            ax.plot([7.21], [1.5], "k*", ms=12, label="paper θref 7.21°")
        for a in aligned:
            if a["step_deg"] == step:
                x = a["aligned_mean_deg"]
                ax.axvline(x, color="C3", lw=0.6, alpha=0.6)
        ax.set_title(f"Δθw = {step:g}° (red: mean plane angle after one alignment, Em = 3°)")
        ax.set_xlabel("θp [°]")
        ax.set_ylabel("|Eθ| + σθ (θn − θp) [°]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    files.append(_save(fig, outdir / "prototype_fig7_fig8.png"))

    # 5. Fig. 9: the methods on the model's clouds.
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    for ax, step in zip(axes, (30.0, 180.0), strict=True):
        for k, m in enumerate(("pca", "ransac", "hough", "msac", "range_ml")):
            t, e = _curve(
                _proto_cells(data, variant="model", metric="paper", method=m, step_deg=step)
            )
            ax.plot(t, e, "-o", ms=4, color=f"C{k}", label=m)
        et = paper["proto_et_deg"]
        ax.axhline(et, color="k", ls="--", lw=0.8, label=f"ET = {et}°")
        ax.set_yscale("log")
        ax.set_title(f"Fig. 9: prototype model, Δθw = {step:g}°")
        ax.set_xlabel("θp [°]")
        ax.set_ylabel("|Eθ| + σθ (θn − θp) [°]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    files.append(_save(fig, outdir / "methods_fig9.png"))

    # 6. The estimators against the Cramér-Rao bound: the cells grouped by geometry and σ (one
    # labelled block each), inside a block by Δθw and then θp.
    fig, ax = plt.subplots(figsize=(12, 4.8))
    rows = data["results"]["crlb"]
    methods = sorted({r["method"] for r in rows})
    cells = sorted({(r["geometry"], r["sigma_mm"], r["step_deg"], r["tilt_deg"]) for r in rows})
    x_of = {c: i for i, c in enumerate(cells)}
    for k, m in enumerate(methods):
        rs = [r for r in rows if r["method"] == m]
        ax.plot(
            [x_of[(r["geometry"], r["sigma_mm"], r["step_deg"], r["tilt_deg"])] for r in rs],
            [r["rms_deg"] / r["bound_deg"] for r in rs],
            "o",
            ms=3,
            color=f"C{k}",
            label=m,
        )
    ax.axhline(1.0, color="k", lw=0.8, label="the bound")
    ax.axhline(1.1, color="k", ls="--", lw=0.6, label="1.1 × the bound")
    blocks = {}
    for c, i in x_of.items():
        blocks.setdefault(c[:2], []).append(i)
    for (geo, sigma), xs in blocks.items():
        if min(xs) > 0:
            ax.axvline(min(xs) - 0.5, color="grey", lw=0.8)
        steps = sorted({c[2] for c in cells if c[:2] == (geo, sigma)})
        ax.text(
            (min(xs) + max(xs)) / 2,
            1.02,
            f"{geo}, σ = {sigma:.3g} mm\nΔθw {', '.join(f'{s:g}' for s in steps)}°",
            transform=ax.get_xaxis_transform(),
            ha="center",
            va="bottom",
            fontsize=8,
        )
    ax.set_xticks([])
    ax.set_xlim(-0.5, len(cells) - 0.5)
    ax.set_yscale("log")
    ax.set_ylabel("RMS normal error / Cramér–Rao bound")
    ax.set_xlabel("cell: geometry and σ per block; inside a block by Δθw, then θp rising")
    ax.grid(True, which="both", axis="y", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.suptitle("Gaussian range noise: each estimator's RMS error over the bound")
    fig.tight_layout()
    files.append(_save(fig, outdir / "crlb_ratio.png"))
    return files


def _save(fig, path: Path) -> str:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path.name


# ---------------------------------------------------------------------------------------------
# Markdown


def _table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def best_reading(data):
    """The reading and metric closest to the paper's |Eθ| + σθ = 0.2637° at θp = 30°,
    Δθw = 180° (the one quoted number no reading misses by construction), and all rows."""
    sc = sorted(data["scorecard"], key=lambda r: abs(math.log(r["e_30_180"] / 0.2637)))
    return sc[0], sc


def summary(data) -> str:
    best, _ = best_reading(data)
    f = data["prototype"]["fit"]
    return (
        f"paper's simulation, θp = 30°, Δθw = 180°: closest {best['noise']} / {best['metric']} "
        f"({best['e_30_180']:.3f}° vs 0.2637°); θref at Δθw = 180° reproduced by no reading\n"
        f"prototype model: σ {f['sigma_mm']:.1f} mm, mounting pitch {f['pitch_deg']:.2f}°, "
        f"incidence bias {f['bias_mm']:.0f} mm"
    )


def write_markdown(data, path: Path, figures) -> None:
    cfg = data["config"]
    paper = data["paper"]
    best, sc = best_reading(data)
    lines = []
    w = lines.append
    cmd = "make reproduce" + (" REPRODUCE_ARGS=--quick" if cfg["quick"] else "")
    w("# The paper, reproduced\n")
    w(
        f"Written by `{cmd}` (bench/reproduce.py, seed {cfg['seed']}) in "
        f"{data['seconds']['total']:.0f} s on this machine (load average "
        f"{data['load'][0]:.1f} from other work while it ran; {data['seconds']['cpu']:.0f} s of "
        "CPU time in two worker processes, i.e. about "
        f"{data['seconds']['cpu'] / 2:.0f} s on two free cores). Every number below comes "
        "from that run; the "
        "figures are in `docs/figures/`, the numbers behind the page in `docs/results.json` "
        "(schema of issue 12) and `docs/results_prototype.json` (the real-LRF effects, with a "
        "`variant` key). "
        + ("**This is a quick run (CI): fewer trials and cells.** " if cfg["quick"] else "")
    )
    w(
        f"\nMonte Carlo: {cfg['trials']} sweeps per cell for pca and range_ml (batched across "
        "trials: one batched 3×3 eigenproblem, one batched Gauss–Newton), "
        + ", ".join(f"{v} for {k}" for k, v in cfg["trials_loop"].items())
        + " (trial by trial, on the first sweeps of the same clouds). The Monte Carlo standard "
        "error of a mean is σθ/√T and of σθ about σθ/√(2T): with 1000 trials 3.2 % and 2.2 % of "
        "σθ. To check a rerun against these numbers: `scripts/run.sh python bench/reproduce.py "
        "--seed 1 --out /tmp/rerun --compare docs/results.json` (it counts the cells whose mean "
        "and σθ agree within 3 combined standard errors).\n"
    )
    w(
        "Error metrics, named in every table: "
        + "; ".join(f"**{k}** = {v}" for k, v in METRIC_TEXT.items())
        + ". Eθ = mean over the trials, σθ its "
        "standard deviation, the maximum error |Eθ| + σθ, and θref = the plate angle where that "
        "reaches ET (linear between the computed angles; **—** = already above ET at θp = 0; "
        "the last angle = never reached). Noise readings of the paper's \"±10 mm\": "
        + "; ".join(f"**{k}** = {v}" for k, v in READING_TEXT.items())
        + ".\n"
    )

    # 1. Which reading reproduces the simulation.
    w("## 1. The paper's simulation (Sec. 3): which reading reproduces it\n")
    w(
        "The paper's tables are not in its text; it quotes: Table 2 Eθ < 0.1167° for θp = 0–30° "
        "at Δθw = 10° (and growing with θp); θref = 7.782° at Δθw = 30° and 3.976° at 180° for "
        "ET = 0.04° (Fig. 3, 5); after one alignment with Em = 3° the plane angle stays below "
        "3.2637° at θp = 30°, Δθw = 180°, i.e. |Eθ| + σθ = 0.2637° there (the aligned angle is "
        "Em plus the error of the first measurement). Ours, PCA, every reading and metric; θref "
        "by the paper's own procedure (its 10° grid of θp, linear in between) and on our fine "
        "grid (1° steps to 12°), ± its Monte Carlo standard error (bootstrap):\n"
    )

    def nv(r, step, coarse=False):
        return _never(data, "paper", r["noise"], r["metric"], step, 0.04, coarse)

    rows = []
    for r in sc:
        rows.append(
            [
                r["noise"],
                r["metric"],
                f"{_f(r['table2_max_mean'], 4)} ({'grows' if r['table2_grows'] else 'falls'})",
                f"{_pm(r['theta_ref_30'], r['theta_ref_30_se'], never=nv(r, 30.0, True))} "
                f"({_pm(r['theta_ref_30_fine'], r['theta_ref_30_fine_se'], never=nv(r, 30.0))})",
                f"{_pm(r['theta_ref_180'], r['theta_ref_180_se'], never=nv(r, 180.0, True))} "
                f"({_pm(r['theta_ref_180_fine'], r['theta_ref_180_fine_se'], nv(r, 180.0))})",
                _f(r["e_0_180"], 4),
                f"{_f(r['e_30_180'], 4)} ± {_f(r['e_30_180_se'], 4)}",
            ]
        )
    rows.append(["**paper**", "", "< 0.1167 (grows)", "7.782", "3.976", "< 0.04", "0.2637"])
    w(
        _table(
            [
                "noise",
                "metric",
                "Table 2: max Eθ, Δθw 10° [°]",
                "θref Δθw 30° [°]",
                "θref Δθw 180° [°]",
                "|Eθ|+σθ θp 0°, 180° [°]",
                "|Eθ|+σθ θp 30°, 180° [°]",
            ],
            rows,
        )
    )
    crlb0 = {
        r["sigma_mm"]: r["bound_deg"]
        for r in data["results"]["crlb"]
        if r["geometry"] == "paper" and r["step_deg"] == 180.0 and r["tilt_deg"] == 0.0
    }
    e30 = min(sc, key=lambda r: abs(math.log(r["e_30_180"] / 0.2637)))
    e30_lit = [r for r in sc if r["noise"] == "uniform"]
    t30 = [r for r in sc if r["theta_ref_30_fine"] is not None]
    t180 = [r for r in sc if r["theta_ref_180_fine"] is not None]
    t2ok = [r for r in sc if r["table2_max_mean"] < 0.1167 and r["table2_grows"]]
    w(
        "\n**From the numbers.** (1) Where the plate is tilted the paper's errors are of the "
        f"size ±10 mm gives: |Eθ| + σθ at θp = 30°, Δθw = 180° is closest with **{e30['noise']} "
        f"noise and the {e30['metric']} metric**, {e30['e_30_180']:.3f}° against 0.2637° "
        f"({100 * (e30['e_30_180'] / 0.2637 - 1):+.0f} %); the paper's literal reading (uniform) "
        "gives "
        + ", ".join(f"{r['e_30_180']:.3f}° ({r['metric']})" for r in e30_lit)
        + ". Table 2's \"Eθ < 0.1167°, growing with θp\" holds for "
        + ", ".join(f"{r['noise']}/{r['metric']}" for r in t2ok)
        + (
            " ("
            + ", ".join(
                f"{r['noise']}/{r['metric']}"
                for r in sc
                if r["metric"] != "normal" and not r["table2_grows"]
            )
            + ": the fold θn ≥ 0 makes Eθ largest at θp = 0). "
            if any(r["metric"] != "normal" and not r["table2_grows"] for r in sc)
            else ". "
        )
        + "(2) The θref values, which sit near θp = 0, are reproduced by no reading: at "
        "Δθw = 30° "
        + (
            "only "
            + ", ".join(
                f"{r['noise']}/{r['metric']} has one "
                f"({_pm(r['theta_ref_30_fine'], r['theta_ref_30_fine_se'])}° on the fine grid"
                + (
                    ", none on the paper's (its error stays below ET at θp = 0, 10, 20, 30°)"
                    if nv(r, 30.0, True)
                    else f", {_pm(r['theta_ref_30'], r['theta_ref_30_se'])}° on the paper's"
                    if r["theta_ref_30"] is not None
                    else ""
                )
                + ")"
                for r in t30
            )
            + ", against 7.782°; its curve runs flat next to ET ("
            + "; ".join(f"{r['e_0_30']:.4f}° at θp = 0, {r['e_10_30']:.4f}° at 10°" for r in t30)
            + "), so θref is poorly determined"
            if t30
            else "none has one"
        )
        + "; at Δθw = 180° "
        + ("none has one" if not t180 else ", ".join(f"{r['noise']}/{r['metric']}" for r in t180))
        + ". None can: θref = 3.976° at Δθw = 180° needs |Eθ| + σθ < 0.04° at θp = 0 with two "
        "scans of 114 beams, and the Cramér–Rao bound on the RMS normal error there (section 7) "
        "is "
        + ", ".join(f"{v:.3f}° for σ = {k:.3g} mm" for k, v in sorted(crlb0.items()))
        + f"; every reading's |Eθ| + σθ at θp = 0 is {min(r['e_0_180'] for r in sc):.3f}° or "
        "more. ET = 0.04° there needs range noise of about 1 mm, a tenth of the sensor's "
        "±10 mm. The folded θn − θp cannot be small at θp = 0 at all (θn ≥ 0). (3) The growth "
        "with θp the paper reports is in our data only in Eθ (PCA's bias along the beams: the "
        "mean of θn − θp and of the signed angle grows with θp, Table 2), not in |Eθ| + σθ of "
        "the normal, which stays flat or falls (Table 3). So the paper's simulation had noise "
        "of the size ±10 mm "
        f"({e30['noise']}, {e30['metric']} metric, fits its θp = 30° number best), but its "
        "θref near θp = 0 comes from something its text does not state — far less noise at "
        "near-normal incidence, or an error curve drawn through zero; with ±10 mm noise and "
        "two scans θref does not exist for ET = 0.04°.\n"
    )
    w(f"![Fig. 3 and Fig. 5 reproduced](figures/{figures[0]})\n" if figures else "")

    # 2. Table 2.
    w("## 2. Table 2 (Δθw = 10°, 36 × 114 = 4104 points, PCA)\n")
    rows = []
    for noise in READING_TEXT:
        for metric in METRIC_TEXT:
            cs = [
                _cell(
                    data,
                    geometry="paper",
                    noise=noise,
                    metric=metric,
                    method="pca",
                    step_deg=10.0,
                    tilt_deg=t,
                )
                for t in COARSE
            ]
            rows.append(
                [noise, metric] + [f"{_f(c['mean_deg'], 4)} / {_f(c['sd_deg'], 4)}" for c in cs]
            )
    w(_table(["noise", "metric"] + [f"θp {t:g}°: Eθ / σθ [°]" for t in COARSE], rows))
    w("\nPaper: Eθ < 0.1167° for θp = 0–30°, \"tends to increase as θp increases\".\n")

    # 3. θref and the aligned angles.
    w("## 3. θref (Fig. 3, Fig. 5) and the plane angles after one alignment\n")
    w(
        "θref for ET = 0.04° on the fine grid (± Monte Carlo standard error); **—** = the error "
        "at θp = 0 is already above ET:\n"
    )
    rows = [
        [
            r["noise"],
            r["metric"],
            _pm(r["theta_ref_30_fine"], r["theta_ref_30_fine_se"]),
            _pm(r["theta_ref_180_fine"], r["theta_ref_180_fine_se"]),
        ]
        for r in sorted(sc, key=lambda r: (r["noise"], r["metric"]))
    ]
    rows.append(["**paper**", "", "7.782", "3.976"])
    w(_table(["noise", "metric", "θref Δθw 30° [°]", "θref Δθw 180° [°]"], rows))
    w(
        "\nAfter one alignment (our manipulator model: the tool turned onto the measured "
        "normal, missing it by exactly Em = 3° in a random direction), the true plane angle "
        "over the trials, and the paper's bound Em + |Eθ| + σθ(θp) in each metric:\n"
    )
    rows = []
    for a in data["aligned"]:
        if a["geometry"] != "paper":
            continue
        rows.append(
            [
                a["noise"],
                f"{a['step_deg']:g}",
                f"{a['tilt_deg']:g}",
                _f(a["aligned_mean_deg"], 3),
                _f(a["aligned_max_deg"], 3),
            ]
            + [_f(a["paper_bound"][m], 4) for m in METRIC_TEXT]
        )
    w(
        _table(
            ["noise", "Δθw [°]", "θp [°]", "aligned mean [°]", "aligned max [°]"]
            + [f"3° + max error ({m})" for m in METRIC_TEXT],
            rows,
        )
    )
    pal = [a for a in data["aligned"] if a["geometry"] == "paper"]
    means = [a["aligned_mean_deg"] for a in pal]
    w(
        "\nPaper: ①②③ \"slightly greater than 3°\" and below θref; at Δθw = 180° below 3.2637°. "
        f"Ours: the aligned angle averages {min(means):.3f}–{max(means):.3f}° in every reading; "
        "the worst trial of 1000 reaches "
        + ", ".join(
            f"{max(a['aligned_max_deg'] for a in pal if (a['noise'], a['step_deg']) == k):.2f}°"
            f" ({k[0]}, {k[1]:g}°)"
            for k in [(n, s) for n in READING_TEXT for s in (30.0, 180.0)]
        )
        + ". But the measurement at that angle has a maximum error above ET = 0.04° in every "
        "reading (section 1), so the second measurement does not meet the paper's ET either.\n"
    )

    # 4. Table 3.
    w("## 4. Table 3 (Δθw = 30…180°, PCA): |Eθ| + σθ [°]\n")
    steps = sorted({c["step_deg"] for c in _cells(data, geometry="paper", method="pca")})
    for noise in READING_TEXT:
        rows = []
        for s in steps:
            row = [f"{s:g}"]
            for t in COARSE:
                vals = [
                    _cell(
                        data,
                        geometry="paper",
                        noise=noise,
                        metric=m,
                        method="pca",
                        step_deg=s,
                        tilt_deg=t,
                    )["max_deg"]
                    for m in METRIC_TEXT
                ]
                row.append(" / ".join(_f(v, 3) for v in vals))
            rows.append(row)
        w(f"**{noise}** ({READING_TEXT[noise]}); each cell normal / paper / signed:\n")
        w(_table(["Δθw [°]"] + [f"θp {t:g}°" for t in COARSE], rows) + "\n")
    w(
        "The paper's statements on Table 3 hold in Eθ and σθ of θn − θp: Eθ grows with θp "
        "(PCA's bias) and hardly changes with Δθw, σθ grows with Δθw (fewer points) — see the "
        "figure; but |Eθ| + σθ of the normal falls with θp.\n"
    )
    if figures:
        w(f"![Table 3](figures/{figures[1]})\n")

    # 5. The prototype.
    proto = data["prototype"]
    fit = proto["fit"]
    c180 = {float(k): v for k, v in proto["paper_curve_180"].items()}
    w("## 5. The prototype (Sec. 4): what a real hand-eye LRF adds\n")
    w(
        "Geometry: d = 68.7 mm, the plate's axis 580 mm from {W}, wrist stops 0..300° "
        "(m = 300°/Δθw + 1, rounded down: 11, 6, 4, 3, 2 scans for Δθw = 30, 60, 90, 120, 180°). "
        "The paper's measured errors (ET = 1.5°): θref 7.21° (Δθw 30°) and 4.316° (180°) for "
        "PCA; at 180° one alignment leaves plane angles 4.9123, 6.2316, 7.3030° with maximum "
        "errors 1.5435, 1.6391, 1.7168°. Those numbers fix the Table 4 curve at Δθw = 180°: "
        "the aligned angle is Em + the error of the first measurement, so |Eθ| + σθ = "
        + ", ".join(f"{v:.4f}° at θp = {k:g}°" for k, v in c180.items())
        + " (the three aligned angles lie on one line of Fig. 8 between θp = 0 and 10°, which "
        "gives the value at 0; that line also passes through θref = 4.316° at 1.5°).\n"
    )
    rows = []
    for noise in READING_TEXT:
        for s in (30.0, 180.0):
            cs = [
                _cell(
                    data,
                    geometry="prototype",
                    noise=noise,
                    metric="paper",
                    method="pca",
                    step_deg=s,
                    tilt_deg=t,
                )
                for t in COARSE
            ]
            rows.append([noise, f"{s:g}"] + [_f(c["max_deg"], 3) for c in cs])
    rows.append(["**paper**", "180"] + [_f(c180[t], 3) for t in COARSE])
    w("Without any real-LRF effect the prototype geometry gives (PCA, θn − θp, |Eθ| + σθ [°]):\n")
    w(_table(["noise", "Δθw [°]"] + [f"θp {t:g}°" for t in COARSE], rows))
    ratios = [
        c180[t]
        / _cell(
            data,
            geometry="prototype",
            noise=n,
            metric="paper",
            method="pca",
            step_deg=180.0,
            tilt_deg=t,
        )["max_deg"]
        for n in READING_TEXT
        for t in COARSE
    ]
    w(
        f"\nThe paper's errors are {min(ratios):.1f}–{max(ratios):.0f}× these (Δθw = 180°) and "
        "grow with θp, ours do not. Each effect, as a "
        "sim option of the pure core (hlrf_sim; docs/sim.md), on Gaussian σ = 10 mm; "
        "|Eθ| + σθ [°] at θp = 0 / 10 / 20 / 30° in the paper's metric, θref at ET = 1.5° "
        "(PCA, paper's grid):\n"
    )
    rows = []
    for v in proto["variants"]:
        row = [v["label"]]
        for s in (30.0, 180.0):
            for metric in ("paper", "normal"):
                cs = {
                    c["tilt_deg"]: c["max_deg"]
                    for c in _proto_cells(
                        data, variant=v["name"], metric=metric, method="pca", step_deg=s
                    )
                }
                row.append(" / ".join(_f(cs.get(t), 2) for t in COARSE))
            row.append(
                _f(
                    _proto_theta(
                        data,
                        variant=v["name"],
                        metric="paper",
                        method="pca",
                        step_deg=s,
                        grid="paper",
                    ),
                    2,
                )
            )
        rows.append(row)
    w(
        _table(
            [
                "effect",
                "30°: θn−θp",
                "30°: normal",
                "θref 30°",
                "180°: θn−θp",
                "180°: normal",
                "θref 180°",
            ],
            rows,
        )
    )
    w(PHYSICS)
    w(
        f"\n**The fit** (bench/reproduce.py `fit_prototype`, in the paper's metric θn − θp): "
        f"the Gaussian σ from the error at θp = 0, Δθw = 180° (linear in σ; no mounting or "
        f"incidence error moves it): **σ = {fit['sigma_mm']:.1f} mm**; then the mounting pitch "
        "and the incidence bias together (they interact), by Nelder–Mead on the misfit of "
        "|Eθ| + σθ at θp = 10, 20, 30°, Δθw = 180° and of the Fig. 7 line at θref = 7.21°, "
        f"Δθw = 30°: a pitch of **{fit['pitch_deg']:.2f}°** (the LRF's central axis tilted "
        "toward the wrist axis; it displaces every scan line by 580 mm × tan δ ≈ "
        f"{580 * math.tan(math.radians(fit['pitch_deg'])):.0f} mm toward the axis, while the "
        f"sweep is assembled at the nominal d) and a bias of **{fit['bias_mm']:.0f} mm × "
        f"(1/cos γ − 1)** ({fit['bias_mm'] * (1 / math.cos(math.radians(30)) - 1):.1f} mm at "
        f"30° incidence, {fit['bias_mm'] * (1 / math.cos(math.radians(45)) - 1):.1f} mm at "
        "45°). hlrf_sim.paper.PROTOTYPE_MODEL holds these sizes, rounded. The model against "
        "the paper:\n"
    )
    rows = []
    for s in (30.0, 180.0):
        cs = {
            c["tilt_deg"]: c
            for c in _proto_cells(data, variant="model", metric="paper", method="pca", step_deg=s)
        }
        rows.append(
            [f"{s:g}"]
            + [_f(cs[t]["max_deg"], 3) for t in COARSE]
            + [
                _f(
                    _proto_theta(
                        data,
                        variant="model",
                        metric="paper",
                        method="pca",
                        step_deg=s,
                        grid="paper",
                    ),
                    2,
                ),
                _f(
                    _proto_theta(
                        data,
                        variant="model",
                        metric="paper",
                        method="pca",
                        step_deg=s,
                        grid="fine",
                    ),
                    2,
                ),
            ]
        )
    rows.append(["paper 30", "", "", "", "", "7.21", ""])
    rows.append(["paper 180"] + [_f(c180[t], 3) for t in COARSE] + ["4.316", ""])
    w(
        _table(
            ["Δθw [°]"]
            + [f"θp {t:g}°" for t in COARSE]
            + ["θref (paper grid) [°]", "θref (fine grid) [°]"],
            rows,
        )
    )
    rows = []
    for a in data["aligned"]:
        if a["variant"] == "model":
            rows.append(
                [
                    f"{a['step_deg']:g}",
                    f"{a['tilt_deg']:g}",
                    _f(a["aligned_mean_deg"], 3),
                    _f(a["aligned_max_deg"], 3),
                    _f(a["paper_bound"]["paper"], 3),
                ]
            )
    w(
        "\nPlane angle after one alignment with Em = 3° on the model (paper, Δθw = 180°: 4.9123, "
        "6.2316, 7.3030° as 3° + the error):\n"
    )
    w(
        _table(
            ["Δθw [°]", "θp [°]", "aligned mean [°]", "aligned max [°]", "3° + max error (θn−θp)"],
            rows,
        )
    )
    w(explain_20x(data))
    if figures:
        w(f"\n![effects](figures/{figures[2]})\n\n![model](figures/{figures[3]})\n")

    # 6. Methods.
    w("## 6. The method comparison (Sec. 4.3, Fig. 9, Tables 5–6)\n")
    w(
        "All five estimators on the same clouds: the prototype model of section 5 (|Eθ| + σθ "
        "of θn − θp [°], θp = 0 / 10 / 20 / 30°). `ransac` is the paper's (N = 4 three-point "
        "planes from α = 0.955, P = 0.999; 2σ threshold; no refit), `hough` our (α, β, d) "
        "accumulator with its least-squares refit, `msac` and `range_ml` ours "
        "(docs/estimators.md). Thresholds 2σ of the model's noise.\n"
    )
    rows = []
    for s in sorted({c["step_deg"] for c in proto["cells"] if c["variant"] == "model"}):
        for m in ("pca", "ransac", "hough", "msac", "range_ml"):
            cs = {
                c["tilt_deg"]: c
                for c in _proto_cells(data, variant="model", metric="paper", method=m, step_deg=s)
            }
            if not cs:
                continue
            n = next(iter(cs.values()))["trials"]
            rows.append([f"{s:g}", m, n] + [_f(cs[t]["max_deg"], 3) for t in COARSE if t in cs])
    w(_table(["Δθw [°]", "method", "trials"] + [f"θp {t:g}°" for t in COARSE], rows))
    rows = []
    for m in ("pca", "ransac", "hough", "msac", "range_ml"):
        p = paper["proto_theta_ref"].get(f"('{m}', 30.0)")
        rows.append(
            [
                m,
                _f(
                    _proto_theta(
                        data,
                        variant="model",
                        metric="paper",
                        method=m,
                        step_deg=30.0,
                        grid="paper",
                    ),
                    2,
                ),
                _f(p, 2) if p else "",
                f"{proto['times_s'][m] * 1000:.3g}",
                _f(paper["times_s"].get(m), 4) if m in paper["times_s"] else "",
            ]
        )
    w(
        f"\nθref at ET = 1.5°, Δθw = 30° (paper's grid), and the median time of one fit on a "
        f"{proto['timing_points']}-point sweep (this machine; the paper: 3.3 GHz quad core, "
        "its prototype's clouds):\n"
    )
    w(
        _table(
            ["method", "θref ours [°]", "θref paper [°]", "time ours [ms]", "time paper [s]"], rows
        )
    )
    w(methods_text(data))
    if figures:
        w(f"\n![Fig. 9](figures/{figures[4]})\n")

    # 7. The limit.
    w("## 7. The limit: the Cramér–Rao bound\n")
    w(CRLB_TEXT)
    rows = []
    for r in data["results"]["crlb"]:
        if r["tilt_deg"] in (0.0, 30.0) and r["method"] in ("pca", "range_ml"):
            rows.append(
                [
                    r["geometry"],
                    f"{r['sigma_mm']:g}",
                    f"{r['step_deg']:g}",
                    f"{r['tilt_deg']:g}",
                    r["method"],
                    _f(r["bound_deg"], 4),
                    _f(r["rms_deg"], 4),
                    _f(r["rms_deg"] / r["bound_deg"], 3),
                ]
            )
    w(
        _table(
            [
                "geometry",
                "σ [mm]",
                "Δθw [°]",
                "θp [°]",
                "method",
                "bound [°]",
                "RMS [°]",
                "RMS / bound",
            ],
            rows,
        )
    )
    ratios = {}
    for r in data["results"]["crlb"]:
        ratios.setdefault(r["method"], []).append(r["rms_deg"] / r["bound_deg"])
    w(
        "\nRMS / bound over every cell (all θp, both geometries, both Gaussian readings): "
        + "; ".join(f"{m} {min(v):.3f}–{max(v):.3f}" for m, v in sorted(ratios.items()))
        + ".\n"
    )
    w(limit_text(data, ratios))
    if figures:
        w(f"\n![CRLB](figures/{figures[5]})\n")

    # 8. calibrate.
    w("## 8. What `calibrate` uses\n")
    from hlrf_sim.paper import PROTOTYPE_MODEL

    w(
        CALIBRATE_TEXT.format(
            sigma=1000 * PROTOTYPE_MODEL["noise"], bias=1000 * PROTOTYPE_MODEL["incidence"].bias
        )
    )
    path.write_text("\n".join(lines) + "\n")


PHYSICS = """
Physical basis of each option:

* **Mounting error** (`mounting_error_rpy`, `mounting_error_translation`): the hand-eye pose
  {W}→{S} is set from the design (d = 68.7 mm) and never calibrated in the paper; a bracket is
  off by a degree and the LRF's optical centre inside its housing by millimetres. The sim
  measures with the true mounting, the detector assembles with the nominal one. A pitch δ of
  the central axis moves each scan line by h·tan δ toward the wrist axis, which scales the
  apparent slope of the plate between opposite scans by (1 − h·tan δ/d): zero error at θp = 0,
  growing with θp, largest with two scans (Δθw = 180°). Yaw (the fan turned in its plane, a
  wrong angle origin) and roll tilt the normal across the tilt plane, which θn − θp hardly
  sees but the normal error does.
* **Incidence-dependent range error** (`incidence_noise_exponent`, `incidence_bias`): the
  returned power of a Lambertian target falls as cos γ and the noise grows with it
  (Soudarissanane et al., "Incidence angle influence on the quality of terrestrial laser
  scanning points", ISPRS Laser Scanning 2009); the footprint stretches by 1/cos γ, and for the
  URG-04LX Kneip et al. ("Characterization of the compact Hokuyo URG-04LX 2D laser range
  scanner", ICRA 2009) and Okubo et al. ("Characterization of the Hokuyo URG-04LX laser
  rangefinder for mobile robot obstacle negotiation", SPIE 7332, 2009) measured range errors
  that depend on the incidence angle and on the surface, faulty readings on shiny surfaces at
  high incidence. A steel plate is shiny. The paper itself explains its growth this way
  (Sec. 4.2: "when the laser beam of the LRF is parallel to the normal vector to the plane,
  the distance error is the smallest"). The noise factor alone (× 1/cos γ) is small at the
  paper's angles (γ ≤ 50°); a bias growing with γ tilts the fans that lie along the tilt
  (Δθw = 30°), not the two fans along the tilt axis at Δθw = 180°.
* **Mixed pixels** (`mixed_pixel_divergence`, `mixed_pixel_background`,
  `mixed_pixel_background_ratio`): a footprint straddling the plate's edge returns light from
  the plate and from what is behind, and a phase-measuring LRF reads a range in between
  (Hebert & Krotkov, "3D measurements from imaging laser radars: how good are they?", 1992;
  seen on the URG-04LX by Okubo et al. 2009, and the main error of the UST-20LX in Cooper et
  al., Photonics 5(2):12, 2018). Here: 1° full divergence (unconfirmed for the UBG-04LX), a
  surface 0.2 m behind the plate. It appears only once the fan reaches an edge, and then as
  jumps, not the smooth growth of Fig. 7–8; on a plate larger than the fan's footprint it does
  nothing.
"""


def explain_20x(data) -> str:
    def e(geo, noise, tilt, metric="paper", step=180.0):
        return _cell(
            data,
            geometry=geo,
            noise=noise,
            metric=metric,
            method="pca",
            step_deg=step,
            tilt_deg=tilt,
        )["max_deg"]

    fit = data["prototype"]["fit"]
    model = {
        c["tilt_deg"]: c["max_deg"]
        for c in _proto_cells(data, variant="model", metric="paper", method="pca", step_deg=180.0)
    }
    sim_u0, proto_u0 = e("paper", "uniform", 0.0), e("prototype", "uniform", 0.0)
    proto_g0, proto_g30 = e("prototype", "gauss", 0.0), e("prototype", "gauss", 30.0)
    sim_u30 = e("paper", "uniform", 30.0)
    paper30 = data["prototype"]["paper_curve_180"]
    p30 = float(paper30["30.0"] if "30.0" in paper30 else paper30[30.0])
    return f"""
**What explains the prototype's ~20× larger errors** (Δθw = 180°, θn − θp, PCA). The paper's
prototype has {p30:.2f}° at θp = 30° where its simulation had 0.26° ({p30 / 0.2637:.0f}×), and
our uniform ±10 mm simulation {sim_u30:.3f}° ({p30 / sim_u30:.0f}×). Three factors, each measured:
(1) the geometry: d = 68.7 mm instead of 115 mm and the plate at 580 mm: the same uniform
noise gives {proto_u0:.3f}° instead of {sim_u0:.3f}° at θp = 0 ({proto_u0 / sim_u0:.2f}×);
(2) the sensor's noise: the prototype's 1.19° at θp = 0 needs Gaussian
σ = {fit['sigma_mm']:.1f} mm ({fit['sigma_mm'] / 5.77:.1f}× uniform ±10 mm's σ; σ = 10 mm
gives {proto_g0:.3f}°); neither
grows with θp ({proto_g30:.3f}° at 30° with σ = 10 mm); (3) the growth with θp, all of it
geometry the detector gets wrong: a mounting pitch of {fit['pitch_deg']:.2f}° (the central axis
tilted toward the wrist axis: each scan line
{580 * math.tan(math.radians(fit['pitch_deg'])):.0f} mm off where the detector puts it) and a
range bias growing with the incidence angle,
{fit['bias_mm']:.0f} mm × (1/cos γ − 1), together take the error from {model[0.0]:.2f}° at θp = 0
to {model[30.0]:.2f}° at 30° (paper: 1.19° to 4.30°). The mounting pitch alone gives the
Δθw = 180° curve, but only the incidence-dependent error makes the Δθw = 30° curve (Fig. 7) grow
as the paper's does — in θn − θp neither a yaw nor a roll of the mounting shows, in the normal
error a yaw of a few degrees would — and the two interact (the pitch tilts the two fans of
Δθw = 180° to different incidences), hence the joint fit. Mixed pixels give jumps once the fan
reaches an edge, not the smooth growth. The fitted bias is large
({fit['bias_mm'] * (1 / math.cos(math.radians(30)) - 1):.0f} mm at 30° incidence): a shiny
steel plate under a phase-measuring LRF is the case where the literature finds the largest
incidence-dependent errors; the mounting pitch is what a hand-eye calibration would remove.
"""


def methods_text(data) -> str:
    paper = data["paper"]
    proto = data["prototype"]

    def e(m, step, tilt):
        for c in _proto_cells(
            data, variant="model", metric="paper", method=m, step_deg=step, tilt_deg=tilt
        ):
            return c["max_deg"]
        return None

    worst, worst_no_ransac = [], []
    for t in COARSE:
        errs = {m: e(m, 180.0, t) for m in ("pca", "ransac", "hough", "msac", "range_ml")}
        worst.append(max(errs, key=errs.get))
        rest = {m: v for m, v in errs.items() if m != "ransac"}
        worst_no_ransac.append(max(rest, key=rest.get))
    ratio = [e("ransac", 180.0, t) / e("pca", 180.0, t) for t in COARSE]
    times = proto["times_s"]
    speed = {m: paper["times_s"][m] / times[m] for m in paper["times_s"]}
    hough_worst = [f"{t:g}°" for t, m in zip(COARSE, worst_no_ransac, strict=True) if m == "hough"]
    r30 = [e("ransac", 30.0, t) / e("pca", 30.0, t) for t in COARSE]
    return f"""
Against the paper: at Δθw = 180° the least accurate method per θp = 0, 10, 20, 30° is
{", ".join(worst)}; the paper's RANSAC with N = 4 has {min(ratio):.0f}–{max(ratio):.0f}× PCA's
error there and {min(r30):.0f}–{max(r30):.0f}× at Δθw = 30°, where the paper finds it
"approximately equal to PCA" (θref 5.98° against 7.21°). With four 3-point hypotheses, a 2σ
inlier count and no refit, a sample of three points from centimetre-noise ranges (with two scans
often all on one scan line) gives a plane degrees off; the paper's RANSAC cannot have met its
numbers on clouds like these. Without RANSAC the least accurate is {", ".join(worst_no_ransac)}:
the paper's "Hough least accurate" holds at θp = {", ".join(hough_worst) or "none"} (our Hough
refits the inliers by least squares; the paper's accumulator peak, whose grid is not in its
text, is not reproduced). Times: ours are {speed["pca"]:.0f}× (PCA), {speed["ransac"]:.0f}×
(RANSAC) and {speed["hough"]:.0f}× (Hough) below the paper's (numpy on one core of this
machine, {proto["timing_points"]} points; the paper: a 3.3 GHz quad core, its own
implementation); the order PCA < RANSAC < Hough is the same.
"""


CRLB_TEXT = """
The range model: beam i leaves o_i along the unit u_i and meets the plane n·x = c at
r_i = (c − n·o_i)/(n·u_i); the LRF reads r_i + ε_i, ε_i independent N(0, σ²). Parametrise the
unit normal near the truth n₀ as n = (n₀ + a e₁ + b e₂)/|n₀ + a e₁ + b e₂| with (e₁, e₂) a
tangent basis, so that the error of the normal is (a, b) to first order, and the offset c. At
the truth (a = b = 0, p_i = o_i + r_i u_i the true hit points):

    ∂r_i/∂a = −(e₁·o_i)/(n₀·u_i) − (c − n₀·o_i)(e₁·u_i)/(n₀·u_i)² = −(e₁·p_i)/(n₀·u_i)
    ∂r_i/∂b = −(e₂·p_i)/(n₀·u_i),        ∂r_i/∂c = 1/(n₀·u_i)

With J the n × 3 matrix of these rows the log-likelihood is −|r̂ − r(a, b, c)|²/(2σ²) + const,
so the Fisher information is F = JᵀJ/σ², and every unbiased estimator has cov(â, b̂, ĉ) ⪰ F⁻¹.
The bound on the RMS angle between the estimated and the true normal is
√([F⁻¹]_aa + [F⁻¹]_bb) (`hlrf_perception.range_fit.plane_crlb`). Special case, checked by hand
in test/test_reproduce.py: θp = 0 (plate z = h), two scans at ψ = 0°, 180° with the fan along
x_w and the origins at y = ±d; by the symmetry of the fan every cross term vanishes and

    [F⁻¹]_aa = σ² / (2 h² Σ_i tan²α_i / cos²α_i),   [F⁻¹]_bb = σ² / (2 d² Σ_i 1/cos²α_i),

(α_i the k beam angles): the tilt across the two lines is set by d, the one along them by the
fan's length. For σ = 10 mm, h = 0.8 m, d = 0.115 m that is 0.391°. range_ml is the maximum
likelihood estimator of this model (Gauss–Newton in range space), so under Gaussian noise it
should attain the bound up to terms of order σ². The bound against each estimator's RMS error
of the normal (metric normal), Gaussian readings:
"""


def limit_text(data, ratios) -> str:
    b = {
        (r["geometry"], r["sigma_mm"]): r["bound_deg"]
        for r in data["results"]["crlb"]
        if r["step_deg"] == 180.0 and r["tilt_deg"] == 0.0
    }
    ml, pca = ratios.get("range_ml", [1.0]), ratios.get("pca", [1.0])
    return f"""
range_ml's RMS error is {min(ml):.3f}–{max(ml):.3f} × the bound over every cell: it attains it,
as the maximum-likelihood estimator of this model should (the Monte Carlo standard error of a
ratio from 1000 trials is about 1.6 %). PCA is {min(pca):.3f}–{max(pca):.3f} × (its bias along
the beams, growing with θp and σ², is the gap). The bound is the accuracy limit of any unbiased
plane estimator on these sweeps: at Δθw = 180°, θp = 0 and σ = 10 mm no method gets below
{b.get(("paper", 10.0), float("nan")):.3f}° (paper's geometry) or
{b.get(("prototype", 10.0), float("nan")):.3f}° (the prototype's), and the paper's
ET = 0.04° there would need σ ≈ {10 * 0.04 / b.get(("paper", 10.0), float("nan")):.1f} mm. The
bound falls as 1/√(number of scans) and, across the scan lines, as 1/d: more scans or a larger
offset are the only ways to a smaller error. Under uniform (bounded) noise it does not bind:
minimax (docs/estimators.md) goes below it; with a real sensor's tails it is the safe limit.
"""


CALIBRATE_TEXT = """
`calibrate` (src/hlrf_bringup/hlrf_bringup/calibrate.py) measures the error of one
measurement as the **angle between the fitted and the true normal** (metric `normal`): it is
what the tool alignment suffers; the paper's θn − θp and the signed angle leave out the
component across the tilt plane and are folded (or signed) at θp = 0, so they understate the
error the loop must bound. The shipped `config/calibration.yaml` is calibrated on a **real-LRF
model**: Gaussian noise σ = {sigma:.1f} mm and an incidence-dependent range bias of
{bias:.0f} mm × (1/cos γ − 1), the sizes fitted to the paper's prototype above
(`hlrf_sim.paper.PROTOTYPE_MODEL`, rounded; reproduce.py says when its fit moves away), on
the sim's default cell (d = 115 mm, plate 800 mm away, wrist stops 0..300°), without a
mounting error (a real cell must calibrate its mounting; `--mounting-error-rpy` shows what an
uncalibrated one costs). With that model the error grows with θp at Δθw = 30°, so θref is a
real reference angle, not the end of the calibrated range; the paper's ET = 0.04° is out of
reach. The options are `calibrate --metric`, `--noise`, `--noise-mm`, `--incidence-bias`,
`--incidence-noise-exponent`, `--mounting-error-rpy`, `--mounting-error-translation`,
`--geometry` and `--plain` (the old uniform ±10 mm model).
"""
