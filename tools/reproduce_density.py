"""Regenerate the kernel-estimation experiments of Sec. 3-4: Figs. 1, 2, 3, Table I and kernel (3.5).

    python tools/reproduce_density.py --out docs/density [--device cpu]

Every estimate comes from particles settled by (3.6) (warpsph.settle), started at the quantiles
of D (an ordered sample, as the paper asks for hydrodynamic starts), with the target D_s of
warpsph.reference.densities; the errors are (3.7) with a = -1.5, b = 2.5, m = 40 for the Gumbel
density and a = -2, b = 2, m = 41 for (4.6). Writes fig1.png, fig2.png, fig3.png,
bias_kernel.png and table.md into --out.
"""

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from warpsph.reference import densities as R  # noqa: E402
from warpsph.settle import clusters, kernel_estimate, settle  # noqa: E402

GUMBEL_SPAN = (-5.0, 15.0)      # where the quantiles and the adaptive D_s are tabulated
TWO_SCALE_SPAN = (-6.0, 6.0)
XI = R.error_points()[:, None]  # (3.7): a = -1.5, b = 2.5, m = 40
XI_TWO_SCALE = R.error_points(-2.0, 2.0, 41)[:, None]
FIG2_N = (25, 50, 100, 200)
FIG2_H = tuple(np.round(np.geomspace(0.05, 1.0, 12), 3))
BIAS_N = (25, 50, 100, 200, 400)
BIAS_H = (0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0)
CAPPED_STEPS = 2000             # for the runs that never settle (clumping kernels)
JITTERED_STARTS = 5             # Table I: more starts, each quantile moved by N(0, 1e-3)
TABLE_I_SIGMA = (4, 6, 8, 10, 15, 20)
PAPER_TABLE_I = {  # sigma: range of f, range of h, mean and max error (x 1e-3)
    4: ((3.8, 63), (0.13, 0.51), 2.3, 5.3), 6: ((2, 28), (0.19, 0.71), 1.3, 3.6),
    8: ((1.3, 15), (0.26, 0.88), 2.2, 4.5), 10: ((1, 9.4), (0.33, 1), 1.1, 2.7),
    15: ((0.4, 3.8), (0.51, 1.6), 1.1, 1.9), 20: ((0.3, 2.2), (0.67, 1.8), 3.2, 5.3),
}


def run(density, span, count, h, target, points, kernel="gaussian", form="direct", h_rule=None, steps=20000,
        device="cpu", jitter=0.0):
    """Settle `count` particles from the quantiles of `density`, moved by `jitter`; return the
    state and rho_sN at `points`."""
    start = R.quantiles(density, count, *span)[:, None] + jitter
    s = settle(start, 1.0 / count, h, target, form=form, kernel=kernel, h_rule=h_rule, steps=steps, device=device)
    return s, kernel_estimate(points, s.positions, 1.0 / count, s.smoothing_length, kernel)


def gumbel(count, h, kernel="gaussian", form="direct", steps=20000, device="cpu"):
    """A fixed-h settle on the Gumbel density with the kernel's own D_s; returns state, (3.7) errors."""
    s, est = run(R.gumbel, GUMBEL_SPAN, count, h, R.smoothed(R.gumbel, kernel, h), XI, kernel, form,
                 steps=steps, device=device)
    return s, R.errors(est, R.gumbel(XI)[0])


def figure1(out, device):
    d = R.gumbel(XI)[0]
    fine = np.linspace(-3, 6, 400)[:, None]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(fine[:, 0], R.gumbel(fine)[0], "k-", label="true density")
    rows, marks = [], {0.2: "^", 0.45: "o"}
    for kernel, h in (("gaussian", 0.2), ("gaussian", 0.45), ("polynomial", 1.0)):
        s, est = run(R.gumbel, GUMBEL_SPAN, 50, h, R.smoothed(R.gumbel, kernel, h), XI, kernel,
                     steps=CAPPED_STEPS, device=device)
        size, interval = clusters(s.positions, h)
        rows.append((kernel, h, *R.errors(est, d), size, interval, s.steps, s.converged))
        if kernel == "gaussian":
            ax.plot(XI[:, 0], est, marks[h], mfc="none", label=f"Gaussian (3.8), h = {h}")
        else:
            ax.plot(fine[:, 0], kernel_estimate(fine, s.positions, 0.02, h, kernel), "--", color="C3",
                    label="polynomial (3.9), h = 1.0")
            ax.plot(s.positions[:, 0], np.full(50, -0.015), "|", color="C3", ms=12,
                    label="polynomial-kernel particles")
    ax.set(xlabel="x", ylabel="density", title="Fig. 1: Gumbel density exp(-x - exp(-x)), N = 50, settled by (3.6)")
    ax.legend(fontsize=8)
    fig.savefig(out / "fig1.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    poly = [(n, *clusters(gumbel(n, 1.0, "polynomial", steps=CAPPED_STEPS, device=device)[0].positions, 1.0))
            for n in (50, 100, 200)]
    return rows, poly


def figure2(out, device):
    bias = [R.kernel_bias(R.gumbel, "gaussian", h)[0] for h in FIG2_H]
    errors = {(n, form): [gumbel(n, h, form=form, device=device)[1][0] for h in FIG2_H]
              for n in FIG2_N for form in ("direct", "symmetric")}
    fig, ax = plt.subplots(figsize=(7, 5))
    for k, n in enumerate(FIG2_N):
        ax.loglog(FIG2_H, errors[n, "direct"], "o-", color=f"C{k}", label=f"N = {n}, (2.18)/(2.19)")
        ax.loglog(FIG2_H, errors[n, "symmetric"], "s--", color=f"C{k}", mfc="none", label=f"N = {n}, (2.23)")
    ax.loglog(FIG2_H, bias, "k-", lw=2, label="bias of the kernel alone, |D_s - D|")
    ax.loglog(FIG2_H, 2 * np.array(bias), "k:", label="2 x bias: (2.23)'s limit for small h")
    ax.set(xlabel="h", ylabel="mean error (3.7)", title="Fig. 2: Gumbel density, Gaussian kernel", ylim=(3e-4, 0.3))
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(out / "fig2.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return bias, errors


def figure3(out, device):
    d = R.two_scale()(XI_TWO_SCALE)[0]
    adaptive = R.adaptive_smoothed(R.two_scale(), 6, 50, *TWO_SCALE_SPAN, cells=600)[0]
    fixed, est_fixed = run(R.two_scale(), TWO_SCALE_SPAN, 50, 0.2, R.two_scale(0.2), XI_TWO_SCALE, device=device)
    var, est_var = run(R.two_scale(), TWO_SCALE_SPAN, 50, 0.2, adaptive, XI_TWO_SCALE, h_rule=6, device=device)
    fine = np.linspace(-2.5, 2.5, 400)[:, None]
    fig, (ax, axh) = plt.subplots(2, 1, figsize=(7, 6.5), height_ratios=(3, 1.2), sharex=True)
    ax.plot(fine[:, 0], R.two_scale()(fine)[0], "k-", label="density (4.6)")
    ax.plot(XI_TWO_SCALE[:, 0], est_fixed, "o", ms=4, label="Gaussian, h = 0.2 for every particle")
    ax.plot(XI_TWO_SCALE[:, 0], est_var, "^", ms=5, mfc="none", label="Gaussian, h per particle, sigma = 6 (4.4)")
    ax.set(ylabel="density", title="Fig. 3: the two-scale density (4.6), N = 50")
    ax.legend(fontsize=8)
    axh.plot(var.positions[:, 0], var.smoothing_length, "^", ms=4, mfc="none", color="C1")
    axh.set(xlabel="x", ylabel="h_j (4.4)")
    fig.savefig(out / "fig3.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return R.errors(est_fixed, d), R.errors(est_var, d), (var.smoothing_length.min(), var.smoothing_length.max())


def table_one(device, seed=0):
    """Per sigma: ranges of f and h, the errors (mean, max) against D_s and D, the bias of D_s, and
    the mean errors against D_s of JITTERED_STARTS more runs from jittered quantiles."""
    rng = np.random.default_rng(seed)
    rows = []
    for sigma in TABLE_I_SIGMA:
        target = R.adaptive_smoothed(R.gumbel, sigma, 50, *GUMBEL_SPAN, cells=500)[0]
        d_s, d = target(XI)[0], R.gumbel(XI)[0]
        s, est = run(R.gumbel, GUMBEL_SPAN, 50, 0.3, target, XI, h_rule=sigma, device=device)
        h = s.smoothing_length
        spread = [R.errors(run(R.gumbel, GUMBEL_SPAN, 50, 0.3, target, XI, h_rule=sigma, device=device,
                               jitter=rng.normal(scale=1e-3, size=(50, 1)))[1], d_s)[0]
                  for _ in range(JITTERED_STARTS)]
        rows.append((sigma, (1 / h.max() ** 2, 1 / h.min() ** 2), (h.min(), h.max()), R.errors(est, d_s),
                     R.errors(est, d), R.errors(d_s, d), spread))
    return rows


def bias_kernel(out, device):
    curves = {}
    for kernel in ("gaussian", "bias_reducing_gaussian"):
        for n in BIAS_N:
            runs = [gumbel(n, h, kernel, steps=CAPPED_STEPS, device=device) for h in BIAS_H]
            curves[kernel, n] = ([e[0] for _, e in runs], [s.converged for s, _ in runs])
    fig, ax = plt.subplots(figsize=(7, 5))
    for k, n in enumerate(BIAS_N):
        for kernel, style in (("gaussian", "-"), ("bias_reducing_gaussian", "--")):
            err, ok = map(np.array, curves[kernel, n])
            ax.loglog(BIAS_H, err, style, color=f"C{k}", label=f"N = {n}, {'Gaussian' if style == '-' else '(3.5)'}")
            ax.loglog(np.array(BIAS_H)[ok], err[ok], "o" if style == "-" else "s", color=f"C{k}", ms=4)
            ax.loglog(np.array(BIAS_H)[~ok], err[~ok], "x", color=f"C{k}", ms=7)
    for kernel, style in (("gaussian", "-"), ("bias_reducing_gaussian", "--")):
        ax.loglog(BIAS_H, [R.kernel_bias(R.gumbel, kernel, h)[0] for h in BIAS_H], style, color="k", lw=2)
    ax.set(xlabel="h", ylabel="mean error (3.7)", ylim=(1e-5, 0.2),
           title="Gaussian (solid) and bias-reducing (3.5) (dashed) kernels, settled;\n"
                 "black: the bias alone; x: still moving after 2000 steps (clumps)")
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(out / "bias_kernel.png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return curves


def monte_carlo(samples=10, seed=1):
    """The paper's argument for (3.5) with random (unsettled) samples of D: min over h of the mean
    error (3.7), averaged over `samples` samples, for each kernel and N."""
    rng = np.random.default_rng(seed)
    hs = np.geomspace(0.05, 2.0, 17)
    rows = []
    for n in (25, 50, 100, 200, 400, 1600, 6400):
        best = {}
        draws = [-np.log(-np.log(rng.uniform(size=(n, 1)))) for _ in range(samples)]  # Gumbel by inversion
        for kernel in ("gaussian", "bias_reducing_gaussian"):
            err = [np.mean([R.errors(kernel_estimate(XI, x, 1.0 / n, h, kernel), R.gumbel(XI)[0])[0] for x in draws])
                   for h in hs]
            best[kernel] = (min(err), hs[int(np.argmin(err))])
        rows.append((n, best["gaussian"], best["bias_reducing_gaussian"]))
    return rows


def crossover(curves, h_index):
    """Smallest N of BIAS_N from which on the (3.5) kernel's error at BIAS_H[h_index] is below the Gaussian's."""
    better = [curves["bias_reducing_gaussian", n][0][h_index] < curves["gaussian", n][0][h_index] for n in BIAS_N]
    for k in range(len(BIAS_N)):
        if all(better[k:]):
            return BIAS_N[k]
    return None


def markdown(fig1, poly, fig2, fig3, table, curves, mc, times) -> str:
    e = lambda v: f"{1e3 * v:.2f}"  # noqa: E731
    lines = ["# Kernel estimation (Gingold & Monaghan 1982, Sec. 3-4)", "",
             "Generated by `python tools/reproduce_density.py --out docs/density`. Particles are settled by",
             "(3.6) with the corrected sign (docs/physics.md), started at the quantiles of D; errors are (3.7)",
             "(absolute, D integrates to 1), a = -1.5, b = 2.5, m = 40 for the Gumbel density. Fixed-h runs",
             "target D_s = D smoothed with the kernel; per-particle-h runs target the expectation of (4.5)",
             "with h(x) from (4.4) (`adaptive_smoothed`). Force form (2.19) unless stated.", "",
             "## Table I: Gumbel density, h per particle from (4.4), N = 50", "",
             "Errors x 1e-3. \"vs D_s\": against the target, the settling error alone (what reproduces the",
             "paper's numbers); \"vs D\": (3.7) as printed, which adds the bias of D_s. \"jittered\": median",
             f"[range] of the mean error vs D_s over {JITTERED_STARTS} starts moved by N(0, 1e-3): the sparse tails",
             "settle into different states, so one run is one draw.", "",
             "| sigma | range of f | paper | range of h | paper | mean err. vs D_s | paper | max err. vs D_s | paper | "
             "jittered | mean / max vs D | bias of D_s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for sigma, f, h, vs_ds, vs_d, bias, spread in table:
        pf, ph, pmean, pmax = PAPER_TABLE_I[sigma]
        lines.append(f"| {sigma} | {f[0]:.2g} < f < {f[1]:.2g} | {pf[0]} < f < {pf[1]} | {h[0]:.2f} < h < {h[1]:.2f} | "
                     f"{ph[0]} < h < {ph[1]} | {e(vs_ds[0])} | {pmean} | {e(vs_ds[1])} | {pmax} | "
                     f"{e(np.median(spread))} [{e(min(spread))}, {e(max(spread))}] | "
                     f"{e(vs_d[0])} / {e(vs_d[1])} | {e(bias[0])} |")
    mean_ours = np.mean([r[3][0] for r in table])
    median_jittered = np.mean([np.median(r[6]) for r in table])
    mean_paper = np.mean([PAPER_TABLE_I[s][2] for s in TABLE_I_SIGMA]) * 1e-3
    lines += ["", f"Mean over sigma of the mean error vs D_s: {e(mean_ours)}e-3 (jittered medians: "
              f"{e(median_jittered)}e-3); the paper: {e(mean_paper)}e-3.", "",
              "## Fig. 1: Gumbel density, N = 50", "",
              "| kernel | h | mean error | max error | particles per cluster | cluster interval / h | steps |",
              "|---|---|---|---|---|---|---|"]
    for kernel, h, mean, mx, size, interval, steps, ok in fig1:
        lines.append(f"| {kernel} | {h} | {mean:.4f} | {mx:.4f} | {size:.2f} | {interval:.2f} | "
                     f"{steps}{'' if ok else ' (not settled)'} |")
    lines += ["", "Polynomial kernel (3.9), h = 1: " + "; ".join(
        f"N = {n}: {size:.1f} particles per cluster, clusters {interval:.2f} h apart"
        for n, size, interval in poly), "",
        "## Fig. 2: mean error (3.7) against h, Gaussian kernel", "",
        "| N | form | min error | at h | error at h = 1.0 / bias |", "|---|---|---|---|---|"]
    bias, errors = fig2
    for (n, form), err in errors.items():
        k = int(np.argmin(err))
        lines.append(f"| {n} | {'(2.19)' if form == 'direct' else '(2.23)'} | {err[k]:.4f} | {FIG2_H[k]} | "
                     f"{err[-1] / bias[-1]:.2f} |")
    (fixed, var, hr) = fig3
    lines += ["", "## Fig. 3: two-scale density (4.6), N = 50, errors on -2 <= x <= 2 (m = 41)", "",
              "| estimate | mean error | max error |", "|---|---|---|",
              f"| h = 0.2 for every particle | {fixed[0]:.4f} | {fixed[1]:.4f} |",
              f"| h per particle, sigma = 6 ({hr[0]:.3f} < h < {hr[1]:.2f}) | {var[0]:.4f} | {var[1]:.4f} |", "",
              f"Max error, variable h / constant h: 1/{fixed[1] / var[1]:.1f} (paper: about 1/6).", "",
              "## Bias-reducing kernel (3.5) against the Gaussian (settled, form (2.19))", "",
              "| N | Gaussian: min error (at h) | (3.5): min error (at h) |", "|---|---|---|"]
    for n in BIAS_N:
        g, b = curves["gaussian", n][0], curves["bias_reducing_gaussian", n][0]
        best_g, best_b = BIAS_H[int(np.argmin(g))], BIAS_H[int(np.argmin(b))]
        lines.append(f"| {n} | {min(g):.4f} ({best_g}) | {min(b):.4f} ({best_b}) |")
    lines += ["", "At a given h the (3.5) kernel beats the Gaussian from N = " + ", ".join(
        f"{crossover(curves, k) or f'> {BIAS_N[-1]}'} at h = {h}" for k, h in enumerate(BIAS_H) if 0.15 <= h <= 0.6)
        + ".", "",
        "Random samples of D, not settled (10 samples each; min over 0.05 <= h <= 2 of the mean error):", "",
        "| N | Gaussian: min error (at h) | (3.5): min error (at h) |", "|---|---|---|"]
    for n, g, b in mc:
        lines.append(f"| {n} | {g[0]:.4f} ({g[1]:.2f}) | {b[0]:.4f} ({b[1]:.2f}) |")
    pays = [n for k, (n, g, b) in enumerate(mc) if all(bb[0] < gg[0] for _, gg, bb in mc[k:])]
    lines += ["", f"With h chosen for each kernel its best, the (3.5) kernel's error is the lower from "
              f"N = {pays[0] if pays else 'never'} on, at an h 1.5-2.5 times the Gaussian's."]
    lines += ["", "## Timings (seconds, on the machine that wrote this table)", "", "| part | s |", "|---|---|"]
    lines += [f"| {name} | {t:.1f} |" for name, t in times.items()]
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path, help="folder for the PNG figures and table.md")
    parser.add_argument("--device", default="cpu", help="Warp device (cpu, cuda:0, ...)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    times = {}

    def timed(name, fn, *a):
        t = time.perf_counter()
        result = fn(*a)
        times[name] = time.perf_counter() - t
        print(f"{name}: {times[name]:.1f} s", flush=True)
        return result

    fig1, poly = timed("Fig. 1", figure1, args.out, args.device)
    fig2 = timed("Fig. 2", figure2, args.out, args.device)
    fig3 = timed("Fig. 3", figure3, args.out, args.device)
    table = timed("Table I", table_one, args.device)
    curves = timed("kernel (3.5), settled", bias_kernel, args.out, args.device)
    mc = timed("kernel (3.5), random samples", monte_carlo)
    (args.out / "table.md").write_text(markdown(fig1, poly, fig2, fig3, table, curves, mc, times))
    print(f"wrote {args.out}/fig1.png, fig2.png, fig3.png, bias_kernel.png, table.md")


if __name__ == "__main__":
    main()
