"""Figures of the seam detector (issue 19): docs/figures/seam_<case>.png for the five joints of
bench/bench_seams.py (seed 0) and docs/figures/seam_crlb.png.

seam_<case>.png: left, the sweep in 3D coloured by detect_seam's labels (unassigned grey), the
two fitted planes as translucent patches around the seam, the seam (its extent) in red and the
torch (its z axis, an arrow from 0.1 m back to the torch point); right, the same seen along the
seam (every point projected along the seam's direction, so a straight joint's plates are lines),
around the seam. Axes in mm, relative to the seam's point.

seam_crlb.png: per joint (fillet, corner, lug) the rms direction and position error of
detect_seam beside the Cramér-Rao bound (bench_seams' definitions), from docs/seams.json when it
exists (the benchmark's full run), else computed here on 20 seeds.

Run: scripts/run.sh python scripts/seam_figures.py [--seeds N] [--recompute]   (~20 s)
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))
import bench_seams as bs  # noqa: E402

from hlrf_perception.seam import SeamConfig, SeamError, detect_seam  # noqa: E402

FIG = ROOT / "docs" / "figures"
JSON = ROOT / "docs" / "seams.json"
PLANE_COLOURS = ("tab:blue", "tab:orange")
GREY = "0.6"
PATCH_LEN = 0.10  # m, beyond the seam's extent at each end (capped)
PATCH_WIDTH = 0.10  # m, across the seam
VIEW_HALF = 0.12  # m, half-width of the along-the-seam view
MAX_POINTS_3D = 5000


def frame(est):
    """An orthonormal frame at the seam: d along it, n the normal of the plane with more points
    (the base plate: horizontal in the plots, toward the sensor), m = n x d across it."""
    d = est.direction
    big = max(est.planes, key=lambda pl: pl.num_points)
    n = big.normal - (big.normal @ d) * d
    n /= np.linalg.norm(n)
    m = np.cross(n, d)
    return d, m, n


def plane_patch(est, i, p):
    """4 corners of a patch of plane i: along the seam's extent (plus a margin), and from the
    seam toward that plane's points (or across both sides when they surround the seam)."""
    pl = est.planes[i]
    d = est.direction
    a = np.cross(pl.normal, d)
    a /= np.linalg.norm(a)
    q = p[est.labels == i] - est.point
    s = q @ a
    if np.median(s) < 0:
        a, s = -a, -s
    lo = 0.0 if np.mean(s > 0) > 0.95 else -PATCH_WIDTH / 2
    hi = lo + PATCH_WIDTH
    e0, e1 = (x - est.point for x in est.extent)
    t0, t1 = sorted((float(e0 @ d), float(e1 @ d)))
    t0, t1 = t0 - min(PATCH_LEN, 0.5 * (t1 - t0)), t1 + min(PATCH_LEN, 0.5 * (t1 - t0))
    # the point on plane i nearest the seam's point (the two coincide for crossing planes)
    base = est.point - (est.point @ pl.normal - pl.offset) * pl.normal
    return np.array(
        [
            base + t0 * d + lo * a,
            base + t1 * d + lo * a,
            base + t1 * d + hi * a,
            base + t0 * d + hi * a,
        ]
    )


def case_figure(case: str, seed: int = 0):
    js = bs.make_sweep(case, seed)
    p = js.sweep.points
    truth = js.world.seam
    try:
        est = detect_seam(js.sweep, SeamConfig())
    except SeamError as e:
        print(f"{case}: no seam ({e})")
        return None
    d_err = bs.dir_error_deg(est.direction, truth.direction)
    p_err = bs.line_distance_mm(est.point, truth)
    d, m, n = frame(est)
    rel = p - est.point
    labels = est.labels
    fig = plt.figure(figsize=(13.5, 6.2))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    rng = np.random.default_rng(0)
    show = rng.permutation(len(p))[:MAX_POINTS_3D]
    mm = 1000.0

    def c3(x):  # seam frame (along, across, normal) in mm
        x = np.atleast_2d(x) - est.point
        return np.stack([x @ d, x @ m, x @ n], axis=1) * mm

    handles = []
    for lab, colour, name in (
        (-1, GREY, "unassigned"),
        (0, PLANE_COLOURS[0], None),
        (1, PLANE_COLOURS[1], None),
    ):
        sel = show[labels[show] == lab]
        k = int(np.count_nonzero(labels == lab))
        if name is None:
            pl = est.planes[lab]
            name = f"plane {lab}: {k} points, rms {pl.rms * mm:.1f} mm"
        else:
            name = f"{name}: {k} points"
        q = c3(p[sel])
        h = ax.scatter(
            q[:, 0], q[:, 1], q[:, 2], s=1.0, c=colour, alpha=0.35, depthshade=False, label=name
        )
        handles.append(h)
    for i in (0, 1):
        corners = c3(plane_patch(est, i, p))
        ax.add_collection3d(
            Poly3DCollection(
                [corners], facecolor=PLANE_COLOURS[i], edgecolor=PLANE_COLOURS[i], alpha=0.25
            )
        )
    ends = c3(np.array(est.extent))
    length = float(np.linalg.norm(est.extent[1] - est.extent[0])) * mm
    (hs,) = ax.plot(
        ends[:, 0],
        ends[:, 1],
        ends[:, 2],
        color="red",
        lw=3,
        label=f"seam: {length:.0f} mm seen; error {d_err:.3f}°, {p_err:.2f} mm "
        f"(sd {math.degrees(est.direction_sd):.3f}°, {est.position_sd * mm:.2f} mm)",
    )
    handles.append(hs)
    tz = est.torch[:3, 2]
    tp = est.torch[:3, 3]
    tail = c3(tp - 0.1 * tz)[0]
    head = c3(tp)[0]
    ax.quiver(*tail, *(head - tail), color="black", lw=2, arrow_length_ratio=0.15)
    (ht,) = ax.plot([], [], color="black", lw=2, label="torch z axis (0.1 m to the torch point)")
    handles.append(ht)
    ax.set_xlabel("along the seam [mm]")
    ax.set_ylabel("across [mm]")
    ax.set_zlabel("normal [mm]")
    lim = max(np.abs(ends[:, 0]).max() + 60, 150)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_zlim(-lim * 0.6, lim * 0.6)
    ax.view_init(elev=25, azim=-60)
    ax.set_title("3D (seam frame; subsampled)", fontsize=10)

    # Along the seam: the cross-section of everything.
    ax2 = fig.add_subplot(1, 2, 2)
    q = np.stack([rel @ m, rel @ n], axis=1) * mm
    for lab, colour in ((-1, GREY), (0, PLANE_COLOURS[0]), (1, PLANE_COLOURS[1])):
        sel = labels == lab
        ax2.scatter(q[sel, 0], q[sel, 1], s=1.5, c=colour, alpha=0.3, lw=0)
    for i in (0, 1):
        corners = plane_patch(est, i, p)
        c2 = np.stack([(corners - est.point) @ m, (corners - est.point) @ n], axis=1) * mm
        ax2.plot(c2[[0, 3], 0], c2[[0, 3], 1], color=PLANE_COLOURS[i], lw=6, alpha=0.35)
    ax2.plot([0], [0], "o", color="red", ms=8)
    t2 = np.array([(tp - 0.1 * tz - est.point) @ m, (tp - 0.1 * tz - est.point) @ n]) * mm
    h2 = np.array([(tp - est.point) @ m, (tp - est.point) @ n]) * mm
    ax2.annotate("", xy=h2, xytext=t2, arrowprops=dict(arrowstyle="-|>", color="black", lw=2))
    # The truth, for reference.
    tr = np.array([(truth.point - est.point) @ m, (truth.point - est.point) @ n]) * mm
    tr = tr - 0  # the true seam crosses this view where its line meets the plane d . x = 0
    rel_t = truth.point - est.point
    k = -(rel_t @ d) / (truth.direction @ d)
    x_t = rel_t + k * truth.direction
    ax2.plot([x_t @ m * mm], [x_t @ n * mm], "x", color="black", ms=9, mew=2, label="true seam")
    ax2.set_xlim(-VIEW_HALF * mm, VIEW_HALF * mm)
    ax2.set_ylim(min(-0.04 * mm, t2[1] - 10, h2[1] - 10), max(0.06 * mm, t2[1] + 10, h2[1] + 10))
    ax2.set_aspect("equal")
    ax2.set_xlabel("across the seam [mm]")
    ax2.set_ylabel("normal [mm] (toward the sensor)")
    ax2.grid(alpha=0.3)
    ax2.set_title("along the seam: all points projected (zoom)", fontsize=10)
    ax2.legend(loc="lower right", fontsize=8)

    what = {
        "lap": f"step {est.step * mm:.1f} mm (true {truth.step * mm:.1f})",
        "butt": f"gap {est.gap * mm:.2f} mm (true {truth.gap * mm:.2f})",
    }.get(est.joint, f"opening {math.degrees(est.opening_angle):.1f}°")
    fig.suptitle(
        f"{case} cell ({bs.CASES[case][1]}), seed {seed}: detect_seam says {est.joint} "
        f"(confidence {est.confidence:.2f}), {what}; {len(p)} points",
        fontsize=11,
    )
    fig.legend(
        handles=handles, loc="lower center", ncol=3, fontsize=8, markerscale=6, frameon=False
    )
    fig.tight_layout(rect=(0, 0.1, 1, 0.95))
    out = FIG / f"seam_{case}.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(f"wrote {out}: {est.message()}")
    return out


def crlb_numbers(seeds: int, recompute: bool):
    """{case: dict(dir_rms_deg, dir_crlb_deg, dir_ratio, pos_rms_mm, pos_crlb_mm, pos_ratio,
    seeds)} from docs/seams.json, or computed on ``seeds`` seeds."""
    if JSON.exists() and not recompute:
        data = json.loads(JSON.read_text())
        out = {c: data["cases"][c]["crlb"] for c in bs.CRLB_CASES}
        return out, f"docs/seams.json ({data['seeds']} seeds per case)"
    out = {}
    for case in bs.CRLB_CASES:
        recs = [bs.run_ours(case, bs.make_sweep(case, k)) for k in range(seeds)]
        ok = [r for r in recs if r["ok"]]
        e_d = np.radians([r["dir"] for r in ok])
        e_p = np.array([r["pos"] for r in ok]) / 1e3
        v_d = np.array([r["crlb_dir"] for r in ok])
        v_p = np.array([r["crlb_pos"] for r in ok])
        rng = np.random.default_rng(19)
        out[case] = dict(
            dir_rms_deg=bs.rms(np.degrees(e_d)),
            dir_crlb_deg=math.degrees(math.sqrt(np.mean(v_d))),
            dir_ratio=bs.boot_ratio(e_d, v_d, rng),
            pos_rms_mm=bs.rms(e_p * 1e3),
            pos_crlb_mm=math.sqrt(np.mean(v_p)) * 1e3,
            pos_ratio=bs.boot_ratio(e_p, v_p, rng),
            seeds=len(ok),
        )
    return out, f"computed here ({seeds} seeds per case)"


def crlb_figure(seeds: int, recompute: bool):
    nums, source = crlb_numbers(seeds, recompute)
    cases = list(bs.CRLB_CASES)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    x = np.arange(len(cases))
    w = 0.36
    for ax, key, unit, title in (
        (axes[0], "dir", "deg", "direction"),
        (axes[1], "pos", "mm", "position (across the seam)"),
    ):
        sym = "°" if unit == "deg" else " mm"
        dig = 3 if unit == "deg" else 2
        ours = [nums[c][f"{key}_rms_{unit}"] for c in cases]
        bound = [nums[c][f"{key}_crlb_{unit}"] for c in cases]
        ratio = [nums[c][f"{key}_ratio"] for c in cases]
        lo = [o * (1 - r[1] / r[0]) for o, r in zip(ours, ratio, strict=True)]
        hi = [o * (r[2] / r[0] - 1) for o, r in zip(ours, ratio, strict=True)]
        ax.bar(
            x - w / 2,
            ours,
            w,
            yerr=[lo, hi],
            capsize=4,
            color="tab:red",
            alpha=0.8,
            label="detect_seam rms: " + ", ".join(f"{o:.{dig}f}" for o in ours) + sym,
        )
        ax.bar(
            x + w / 2,
            bound,
            w,
            color="0.55",
            label="CRLB rms: " + ", ".join(f"{b:.{dig}f}" for b in bound) + sym,
        )
        ax.plot(
            [],
            [],
            " ",
            label="ours / CRLB: " + ", ".join(f"{r[0]:.2f}" for r in ratio) + " (bars: 95 % CI)",
        )
        for xi, o, r, h in zip(x, ours, ratio, hi, strict=True):
            ax.annotate(
                f"{r[0]:.2f}x\n[{r[1]:.2f}, {r[2]:.2f}]",
                (xi - w / 2, o + h),
                xytext=(0, 4),
                textcoords="offset points",
                ha="center",
                va="bottom",
                fontsize=8,
            )
        top = max(max(o + h for o, h in zip(ours, hi, strict=True)), max(bound))
        ax.set_ylim(0, top * 1.55)
        ax.set_xticks(x, [f"{c}\n({bs.CASES[c][1]})" for c in cases])
        ax.set_ylabel(f"rms error [{sym.strip()}]")
        ax.set_title(f"{title} (target: ≤ 1.3x the CRLB for fillet, corner)", fontsize=10)
        ax.legend(fontsize=8, loc="upper left", title="fillet, corner, lug", title_fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(
        f"Seam error against the Cramér-Rao bound, σ = 10 mm/√3 (uniform ±10 mm noise); {source}",
        fontsize=11,
    )
    fig.tight_layout(rect=(0, 0, 1, 0.94))
    out = FIG / "seam_crlb.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(f"wrote {out} from {source}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--seeds", type=int, default=20, help="seeds for seam_crlb.png without the JSON"
    )
    ap.add_argument("--recompute", action="store_true", help="ignore docs/seams.json")
    ap.add_argument("--only", default=None, help="comma-separated cases (default all)")
    args = ap.parse_args(argv)
    FIG.mkdir(parents=True, exist_ok=True)
    cases = args.only.split(",") if args.only else list(bs.CASES)
    for case in cases:
        case_figure(case)
    crlb_figure(args.seeds, args.recompute)
    return 0


if __name__ == "__main__":
    sys.exit(main())
