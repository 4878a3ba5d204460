#!/usr/bin/python3
"""Plot teleop-sim traces in the manner of Franken, Misra & Stramigioli (IROS 2010).

Above 500 lines: one figure per function, sharing the page style and the CSV reader; the
figures are checked together (tests/plot).

Usage:
    plot_figures.py [--fig4 DIR] [--sec5 NONE_DIR COMPENSATED_DIR] [--mismatch DIR] [--delay DIR] --out OUTDIR
    plot_figures.py --calibration DIR/calibration.json --out DIR
    plot_figures.py --stop last-stop.csv --out DIR

Inputs are the output directories of
    teleop-sim fig4 --out DIR                      (trace.csv + summary.json)
    teleop-sim sec5 --estimator none --out DIR     (trace.csv + summary.json)
    teleop-sim sec5 --estimator windowed --out DIR (or paper / exact)
    teleop-sim mismatch --out DIR                  (summary.json)
    teleop-sim delay --out DIR                     (summary.json)
    teleopd calibrate --out DIR                    (calibration.json)
    teleopd --summary FILE (at any stop)           (last-stop.csv beside FILE)

Outputs (PNG):
    OUTDIR/fig4.png       position, Coulomb and viscous dissipated energy:
                          physical, uncompensated (eq. 7/9, per sample) and
                          compensated (paper eq. 21, exact, windowed).    [--fig4]
    OUTDIR/fig5_fig6.png  master/slave position and environment/master force,
                          without (left, Fig. 5) and with (right, Fig. 6)
                          dissipated-energy compensation.                 [--sec5]
    OUTDIR/energy.png     tank level, friction dissipated vs reclaimed and
                          modulated-damper energy for both sec5 runs.     [--sec5]
    OUTDIR/mismatch.png   reclaim (median, min) and max excess against the
                          configured / true friction ratio, per plant.    [--mismatch]
    OUTDIR/delay.png      RMS position and force error against round-trip
                          delay, per jitter and loss, with the local
                          controller's on the same seeds; below, both tanks'
                          minimum and the energy created (ground truth).   [--delay]
    OUTDIR/calibration.png per calibrated axis: torque against velocity with the
                          fit and its lower bound; torque against position
                          (ripple); the standstill noise histogram with its
                          Gaussian.                                        [--calibration]
    OUTDIR/last-stop.png  the flight recorder's cycles up to a stop: positions,
                          torques commanded and reported by the drives, the
                          tank and its books, the held feedback; the stop's
                          cycle and cause marked.                          [--stop]

Needs only the standard library and matplotlib (Debian: python3-matplotlib,
which installs for /usr/bin/python3). Rendering is headless (Agg).
Exit status: 0 on success, 1 on a missing/malformed input, 2 on bad usage.
"""

import argparse
import csv
import json
import math
import os
import sys

# Each plotted line is reduced to at most about this many points (min/max per
# bucket, so peaks and noise envelopes survive). 20001-row traces are 10 kHz
# worth of detail that a 1400 px wide PNG cannot show anyway.
MAX_PLOT_POINTS = 4000

FIG4_ESTIMATORS = ("paper", "exact", "windowed")
FIG4_LABELS = {
    "paper": "compensated: paper (eq. 21)",
    "exact": "compensated: exact",
    "windowed": "compensated: windowed",
}
SEC5_COLUMNS = (
    "time_s", "master_position_m", "slave_position_m", "environment_force_N",
    "master_force_N", "tank_J", "friction_dissipated_J", "reclaimed_J",
    "damper_energy_J",
)
SEC5_SUMMARY_KEYS = (
    "estimator", "friction_dissipated_J", "reclaimed_J", "damper_energy_J",
    "rms_force_error_N",
)

# Colours: physical truth black; uncompensated red; compensated variants
# blue / green / purple; run "none" grey-orange, compensated run blue.
C_PHYS = "black"
C_UNCOMP = "tab:red"
C_EST = {"paper": "tab:blue", "exact": "tab:green", "windowed": "tab:purple"}
# paper and exact nearly coincide for viscous friction: distinct dashes keep both visible
LS_EST = {"paper": "-", "exact": (0, (6, 3)), "windowed": "-"}
C_MASTER = "tab:blue"
C_SLAVE = "tab:orange"
C_ENV = "tab:red"
C_RUN = ("tab:orange", "tab:blue")


class InputError(Exception):
    """A missing file, column or key; the message says which."""


def fail(msg):
    print(f"plot_figures.py: error: {msg}", file=sys.stderr)
    sys.exit(1)


def import_pyplot():
    try:
        import matplotlib
    except ImportError:
        fail(f"matplotlib is not importable by {sys.executable}; install "
             "python3-matplotlib (Debian) and run the script with /usr/bin/python3")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def read_trace(directory, columns):
    """Read DIR/trace.csv; return {column: [float, ...]} for `columns`."""
    path = os.path.join(directory, "trace.csv")
    if not os.path.isfile(path):
        raise InputError(f"missing file {path}")
    with open(path, newline="") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise InputError(f"{path} is empty") from None
        missing = [c for c in columns if c not in header]
        if missing:
            raise InputError(f"{path}: missing column(s) {', '.join(missing)}")
        idx = [header.index(c) for c in columns]
        data = [[] for _ in columns]
        for lineno, row in enumerate(reader, start=2):
            if not row:
                continue
            try:
                for out, i in zip(data, idx):
                    out.append(float(row[i]))
            except (IndexError, ValueError):
                raise InputError(f"{path}:{lineno}: malformed row") from None
    if not data[0]:
        raise InputError(f"{path} has a header but no data rows")
    return dict(zip(columns, data))


def load_summary_json(directory):
    """DIR/summary.json as written by teleop-sim, and its path (for messages)."""
    path = os.path.join(directory, "summary.json")
    if not os.path.isfile(path):
        raise InputError(f"missing file {path}")
    try:
        with open(path) as f:
            return json.load(f), path
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: invalid JSON ({e})") from None


def read_summary(directory, keys):
    summary, path = load_summary_json(directory)
    missing = [k for k in keys if k not in summary]
    if missing:
        raise InputError(f"{path}: missing key(s) {', '.join(missing)}")
    return summary


def decimate(t, y, max_points=MAX_PLOT_POINTS):
    """Min/max decimation: per bucket keep the min and the max sample in time order."""
    n = len(t)
    if n <= max_points:
        return t, y
    buckets = max_points // 2
    step = n / buckets
    td, yd = [], []
    for b in range(buckets):
        lo = int(b * step)
        hi = min(n, int((b + 1) * step))
        if hi <= lo:
            continue
        seg = y[lo:hi]
        imin = lo + min(range(len(seg)), key=seg.__getitem__)
        imax = lo + max(range(len(seg)), key=seg.__getitem__)
        for i in sorted({imin, imax}):
            td.append(t[i])
            yd.append(y[i])
    if td[-1] != t[-1]:  # keep the final value (legends quote it)
        td.append(t[-1])
        yd.append(y[-1])
    return td, yd


def same_series(a, b, tol=1e-9):
    return len(a) == len(b) and all(abs(x - y) <= tol * (1 + abs(x)) for x, y in zip(a, b))


def plot(ax, t, y, **kw):
    td, yd = decimate(t, y)
    return ax.plot(td, yd, **kw)


def style_axes(ax):
    ax.grid(True, alpha=0.3)
    ax.margins(x=0)


# --------------------------------------------------------------------------- fig4

def fig4_columns():
    cols = ["time_s", "position_m", "physical_coulomb_J", "physical_viscous_J",
            "paper_uncompensated_coulomb_J", "paper_uncompensated_viscous_J"]
    for e in FIG4_ESTIMATORS:
        cols += [f"{e}_compensated_coulomb_J", f"{e}_compensated_viscous_J"]
    return cols


def plot_fig4(plt, directory, out_path):
    tr = read_trace(directory, fig4_columns())
    summary = read_summary(directory, ())
    t = tr["time_s"]

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(10, 10),
                             gridspec_kw={"height_ratios": [1, 1.4, 1.4]})
    ax_q, ax_c, ax_v = axes

    plot(ax_q, t, tr["position_m"], color=C_PHYS, lw=1.2, label="position q")
    ax_q.set_ylabel("Position (m)")
    ax_q.legend(loc="upper right", fontsize=9)
    ax_q.set_title("Imposed sinusoidal motion", fontsize=10, loc="left")

    for ax, kind, name in ((ax_c, "coulomb", "Coulomb"), (ax_v, "viscous", "Viscous")):
        def final(col):
            return tr[col][-1]
        phys = f"physical_{kind}_J"
        unc = f"paper_uncompensated_{kind}_J"
        plot(ax, t, tr[phys], color=C_PHYS, lw=2.2,
             label=f"physical ({final(phys):.3g} J)")
        plot(ax, t, tr[unc], color=C_UNCOMP, lw=1.4, ls="--",
             label=f"noise uncompensated, eq. {'7' if kind == 'coulomb' else '9'} "
                   f"({final(unc):.3g} J)")
        for e in FIG4_ESTIMATORS:
            col = f"{e}_compensated_{kind}_J"
            plot(ax, t, tr[col], color=C_EST[e], lw=1.6, ls=LS_EST[e],
                 label=f"{FIG4_LABELS[e]} ({final(col):.3g} J)")
        sym = "E_c" if kind == "coulomb" else "E_v"
        ax.set_ylabel(f"${sym}$ (J)")
        ax.set_title(f"{name} friction: dissipated energy (final value at "
                     f"t = {t[-1]:.4g} s in legend)", fontsize=10, loc="left")
        ax.legend(loc="upper left", fontsize=9)
        ax.set_ylim(bottom=0)

    for ax in axes:
        style_axes(ax)
    ax_v.set_xlabel("Time (s)")

    extra = []
    for k in ("seed", "window", "noise_margin"):
        if k in summary:
            extra.append(f"{k} {summary[k]}")
    fig.suptitle("Fig. 4 \u2014 energy dissipated by Coulomb and viscous friction: "
                 "estimation with and without noise compensation"
                 + (f"\nteleop-sim fig4 ({', '.join(extra)})" if extra else ""),
                 fontsize=12)
    fig.tight_layout()
    fig.savefig(out_path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- sec5

def load_sec5(directory):
    tr = read_trace(directory, SEC5_COLUMNS)
    summary = read_summary(directory, SEC5_SUMMARY_KEYS)
    return tr, summary


def run_label(summary):
    return f"estimator {summary['estimator']}"


def plot_fig5_fig6(plt, runs, out_path):
    fig, axes = plt.subplots(2, 2, sharex=True, sharey="row", figsize=(14, 8))
    panel_names = ("Fig. 5 \u2014 without friction compensation",
                   "Fig. 6 \u2014 with friction compensation")
    for col, ((tr, s), name) in enumerate(zip(runs, panel_names)):
        t = tr["time_s"]
        ax_q, ax_f = axes[0][col], axes[1][col]
        plot(ax_q, t, tr["master_position_m"], color=C_MASTER, lw=1.4, label="master")
        plot(ax_q, t, tr["slave_position_m"], color=C_SLAVE, lw=1.4, ls="--", label="slave")
        plot(ax_f, t, tr["master_force_N"], color=C_MASTER, lw=0.8, alpha=0.8,
             label="master (fed back to user)")
        plot(ax_f, t, tr["environment_force_N"], color=C_ENV, lw=1.8, zorder=3,
             label="environment (slave interaction)")
        ax_q.set_title(f"{name}\n{run_label(s)}: damper energy "
                       f"{s['damper_energy_J']:.3g} J, RMS force error "
                       f"{s['rms_force_error_N']:.3g} N", fontsize=10)
        ax_f.axhline(0, color="grey", lw=0.6)
        ax_f.set_xlabel("Time (s)")
        for ax in (ax_q, ax_f):
            style_axes(ax)
        if col == 0:
            ax_q.set_ylabel("Position (m)")
            ax_f.set_ylabel("Force (N)")
        ax_q.legend(loc="upper right", fontsize=9)
        ax_f.legend(loc="lower left", fontsize=9)
    fig.suptitle("Section V-B \u2014 bilateral telemanipulation response "
                 "(master q_m = 0.25 sin t, soft wall at q_w = \u22120.2 m)", fontsize=12)
    fig.tight_layout()
    fig.savefig(out_path, dpi=110)
    plt.close(fig)


def plot_energy(plt, runs, out_path):
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(10, 10))
    ax_tank, ax_rec, ax_damp = axes
    for (tr, s), color in zip(runs, C_RUN):
        t = tr["time_s"]
        lbl = run_label(s)
        plot(ax_tank, t, tr["tank_J"], color=color, lw=1.2,
             label=f"{lbl} (final {tr['tank_J'][-1]:.3g} J)")
        diss = s["friction_dissipated_J"]
        ratio = s.get("reclaim_ratio", s["reclaimed_J"] / diss if diss else 0.0)
        plot(ax_rec, t, tr["reclaimed_J"], color=color, lw=1.6,
             label=f"reclaimed, {lbl} ({s['reclaimed_J']:.3g} J, {100 * ratio:.1f} %)")
        plot(ax_damp, t, tr["damper_energy_J"], color=color, lw=1.6,
             label=f"{lbl} ({s['damper_energy_J']:.3g} J)")
    # Physical friction dissipation depends only on the slave motion: one curve
    # when both runs agree, otherwise one per run.
    (tr0, s0), (tr1, s1) = runs
    if same_series(tr0["time_s"], tr1["time_s"]) and same_series(
            tr0["friction_dissipated_J"], tr1["friction_dissipated_J"]):
        plot(ax_rec, tr0["time_s"], tr0["friction_dissipated_J"], color=C_PHYS, lw=2.2,
             zorder=1, label=f"friction dissipated, physical, both runs "
                             f"({s0['friction_dissipated_J']:.3g} J)")
    else:
        for (tr, s), ls in zip(runs, ("-", ":")):
            plot(ax_rec, tr["time_s"], tr["friction_dissipated_J"], color=C_PHYS, lw=1.8,
                 ls=ls, zorder=1, label=f"friction dissipated, physical, {run_label(s)} "
                                        f"({s['friction_dissipated_J']:.3g} J)")

    ax_tank.set_ylabel("Tank energy (J)")
    ax_tank.set_title("Passivity-layer energy tank level", fontsize=10, loc="left")
    top = max(max(tr["tank_J"]) for tr, _ in runs)
    ax_tank.set_ylim(0, 1.3 * top if top > 0 else 1.0)  # headroom for the legend
    ax_rec.set_ylabel("Energy (J)")
    ax_rec.set_title("Slave friction: physically dissipated vs reclaimed into the tank "
                     "(cumulative)", fontsize=10, loc="left")
    ax_damp.set_ylabel("Energy (J)")
    ax_damp.set_title("Energy extracted from the user by the modulated damper (cumulative)",
                      fontsize=10, loc="left")
    ax_damp.set_xlabel("Time (s)")
    for ax in axes:
        style_axes(ax)
    ax_tank.legend(loc="upper left", fontsize=9, ncol=2)
    ax_rec.legend(loc="upper left", fontsize=9)
    ax_damp.legend(loc="upper left", fontsize=9)
    fig.suptitle("Section V-B \u2014 energy balance without and with dissipated-energy "
                 "compensation", fontsize=12)
    fig.tight_layout()
    fig.savefig(out_path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- mismatch

MISMATCH_KEYS = ("plant", "ratio", "reclaim_ratio_min", "reclaim_ratio_median", "max_excess_J",
                 "model_bound_active_fraction")


def load_mismatch(directory):
    path = os.path.join(directory, "summary.json")
    try:
        with open(path) as f:
            summary = json.load(f)
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not JSON: {e}")
    cases = summary.get("cases")
    if summary.get("experiment") != "mismatch" or not isinstance(cases, list) or not cases:
        raise InputError(f"{path}: expected the summary of 'teleop-sim mismatch' with a list of cases")
    for i, c in enumerate(cases):
        missing = [k for k in MISMATCH_KEYS if k not in c]
        if missing:
            raise InputError(f"{path}: case {i}: missing {', '.join(missing)}")
    return cases


def plot_mismatch(plt, cases, out_path):
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    plants = sorted({c["plant"] for c in cases}, key=[c["plant"] for c in cases].index)
    for plant in plants:
        rows = sorted((c for c in cases if c["plant"] == plant), key=lambda c: c["ratio"])
        ratios = [c["ratio"] for c in rows]
        line, = top.plot(ratios, [100 * c["reclaim_ratio_median"] for c in rows], marker="o", label=f"{plant} median")
        top.plot(ratios, [100 * c["reclaim_ratio_min"] for c in rows], ls="--", color=line.get_color(),
                 label=f"{plant} min")
        bottom.plot(ratios, [1e3 * (c["max_excess_J"] or 0.0) for c in rows], marker="o", color=line.get_color(),
                    label=plant)
    top.axhline(100, color=C_PHYS, lw=0.8)
    top.set_ylabel("reclaimed / dissipated [%]")
    top.set_title("friction configured wrong: reclaim through min(model bound, energy balance)")
    bottom.axhline(1.0, color=C_UNCOMP, lw=0.8, ls=":", label="limit 1 mJ")
    bottom.set_ylabel("max reclaimed - dissipated [mJ]")
    bottom.set_xlabel("configured / true friction")
    for ax in (top, bottom):
        ax.set_xscale("log")
        ax.minorticks_off()
        ax.set_xticks(sorted({c["ratio"] for c in cases}))
        ax.set_xticklabels([f"{r:g}" for r in sorted({c["ratio"] for c in cases})])
        style_axes(ax)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_path, dpi=120)
    plt.close(fig)


# --------------------------------------------------------------------------- delay

DELAY_KEYS = ("delay_ms", "jitter", "loss", "tank_min_master_J", "tank_min_slave_J", "energy_created_J",
              "rms_force_error_N", "rms_position_error_m")


def load_delay(directory):
    summary, path = load_summary_json(directory)
    cases = summary.get("cases")
    if summary.get("experiment") != "delay" or not isinstance(cases, list) or not cases:
        raise InputError(f"{path}: expected the summary of 'teleop-sim delay' with a list of cases")
    for i, c in enumerate(cases):
        missing = [k for k in DELAY_KEYS if k not in c]
        if missing:
            raise InputError(f"{path}: case {i}: missing {', '.join(missing)}")
    # The local controller on the same seeds (one shared tank), if the summary has it.
    local = summary.get("local")
    if local is not None and (not isinstance(local, dict) or
                              any(k not in local for k in ("rms_force_error_N", "rms_position_error_m"))):
        raise InputError(f"{path}: 'local': expected rms_force_error_N and rms_position_error_m")
    return cases, local


def plot_delay(plt, delay, out_path):
    cases, local = delay
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    top, middle, bottom = axes
    links = sorted({(c["jitter"], c["loss"]) for c in cases})
    for jitter, loss in links:
        rows = sorted((c for c in cases if c["jitter"] == jitter and c["loss"] == loss), key=lambda c: c["delay_ms"])
        delays = [c["delay_ms"] for c in rows]
        label = f"jitter {100 * jitter:g} %, loss {100 * loss:g} %"
        ls = "-" if jitter == 0 else "--"
        line, = top.plot(delays, [1e3 * c["rms_position_error_m"] for c in rows], marker="o", ls=ls, label=label)
        middle.plot(delays, [c["rms_force_error_N"] for c in rows], marker="o", ls=ls, color=line.get_color())
        bottom.plot(delays, [1e3 * min(c["tank_min_master_J"], c["tank_min_slave_J"]) for c in rows], marker="o",
                    ls=ls, color=line.get_color())
        bottom.plot(delays, [1e3 * c["energy_created_J"] for c in rows], marker="x", ls=":", color=line.get_color())
    if local is not None:
        top.axhline(1e3 * local["rms_position_error_m"], color=C_PHYS, lw=0.8, ls="-.", label="local, one tank")
        middle.axhline(local["rms_force_error_N"], color=C_PHYS, lw=0.8, ls="-.")
    top.set_ylabel("RMS master - slave position [mm]")
    top.set_title("master and slave on two PCs: tracking against round-trip delay")
    middle.set_ylabel("RMS master force - environment force [N]")
    bottom.axhline(0.0, color=C_PHYS, lw=0.8)
    bottom.axhline(1.0, color=C_UNCOMP, lw=0.8, ls=":", label="limit 1 mJ")
    bottom.set_ylabel("tank min (o), created (x) [mJ]")
    bottom.set_xlabel("round-trip delay [ms]")
    for ax in axes:
        style_axes(ax)
    top.legend(fontsize=7, ncol=2)
    bottom.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_path, dpi=120)
    plt.close(fig)


# --------------------------------------------------------------------------- calibration

def load_calibration(path):
    """Read teleopd calibrate's calibration.json; check the keys the plot needs."""
    if not os.path.isfile(path):
        raise InputError(f"missing file {path}")
    try:
        with open(path) as f:
            data = json.load(f)
    except json.JSONDecodeError as e:
        raise InputError(f"{path}: not JSON: {e}") from None
    axes = data.get("axes")
    if not isinstance(axes, list) or not axes:
        raise InputError(f"{path}: expected a non-empty list 'axes'")
    for a in axes:
        for key in ("side", "axis", "coulomb", "coulomb_negative", "viscous", "noise_sigma", "segments",
                    "ripple", "noise_histogram"):
            if key not in a:
                raise InputError(f"{path}: axis {a.get('side', '?')} {a.get('axis', '?')}: missing '{key}'")
    return data


def plot_calibration(plt, data, path):
    axes = data["axes"]
    fig, grid = plt.subplots(len(axes), 3, figsize=(15, 4.2 * len(axes)), squeeze=False)
    for row, a in zip(grid, axes):
        name = f"{a['side']} axis {a['axis']}"
        # Torque against velocity: the segments with their errors, the fit and its lower bound.
        ax = row[0]
        segs = a["segments"]
        for kind, colour, label in (("in_fit", "C0", "in the fit"), ("stribeck", "C3", "Stribeck (above the fit)"),
                                    ("contact", "C7", "contact (excluded)")):
            pts = [s for s in segs if s.get(kind)]
            if pts:
                ax.errorbar([s["velocity"] for s in pts], [s["mean_torque"] for s in pts],
                            yerr=[2 * s["standard_error"] for s in pts], fmt="o", ms=4, color=colour,
                            label=label)
        vmax = max([abs(s["velocity"]) for s in segs] or [1.0])
        ip, im, bv = a["coulomb"], a["coulomb_negative"], a["viscous"]
        for sign in (1, -1):
            v = [sign * vmax * k / 50 for k in range(1, 51)]
            fit = [(ip["estimate"] if sign > 0 else -im["estimate"]) + bv["estimate"] * x for x in v]
            low = [sign * ((ip["lower_bound"] if sign > 0 else im["lower_bound"]) + bv["lower_bound"] * abs(x))
                   for x in v]
            ax.plot(v, fit, "k-", lw=1, label="fit" if sign > 0 else None)
            ax.plot(v, low, "k--", lw=1, label="95 % lower bound (magnitude)" if sign > 0 else None)
        ax.axhline(0, color="0.8", lw=0.5)
        ax.axvline(0, color="0.8", lw=0.5)
        ax.set_xlabel("velocity (m/s or rad/s)")
        ax.set_ylabel("mean torque (N or N·m)")
        ax.set_title(f"{name}: I+ {ip['estimate']:.4g} (≥ {ip['lower_bound']:.4g}), "
                     f"I- {im['estimate']:.4g} (≥ {im['lower_bound']:.4g}), b_v {bv['estimate']:.4g}",
                     fontsize=9)
        ax.legend(fontsize=7)
        # Torque against position: the friction's variation along the travel.
        ax = row[1]
        rp = a["ripple"]
        ax.plot(rp.get("position", []), rp.get("residual", []), "C1.-", lw=0.8)
        ax.axhline(0, color="0.8", lw=0.5)
        ax.set_xlabel("position (m or rad)")
        ax.set_ylabel("friction - its segment mean (N or N·m)")
        sig = "significant" if rp.get("significant") else "not significant"
        ax.set_title(f"ripple: amplitude {rp.get('amplitude', 0):.3g} ({sig})", fontsize=9)
        # Standstill noise: histogram and the Gaussian of the estimated sigma.
        ax = row[2]
        h = a["noise_histogram"]
        centre, count = h.get("centre", []), h.get("count", [])
        if len(centre) > 1:
            width = centre[1] - centre[0]
            ax.bar(centre, count, width=width, color="C2", alpha=0.6, label="standstill positions (detrended)")
            sigma = a["noise_sigma"]["estimate"]
            total = sum(count)
            if sigma > 0:
                xs = [centre[0] + (centre[-1] - centre[0]) * k / 200 for k in range(201)]
                ys = [total * width * math.exp(-0.5 * (x / sigma) ** 2) / (sigma * math.sqrt(2 * math.pi)) for x in xs]
                ax.plot(xs, ys, "k-", lw=1, label=f"Gaussian, sigma {sigma:.3g}")
        ax.set_xlabel("position - trend (m or rad)")
        ax.set_ylabel("samples")
        ax.set_title(f"noise sigma {a['noise_sigma']['estimate']:.3g} (≤ {a['noise_sigma']['upper_bound']:.3g}), "
                     f"step {a.get('quantization_step', 0):.3g}", fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(f"teleopd calibrate, {data.get('date', '')}{' --quick' if data.get('quick') else ''}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- last stop

STOP_HEADER_KEYS = ("cause", "cycle", "time_s", "rows", "joints")


def stop_columns(joints):
    """The per-joint columns the plot reads, as teleopd names them (a suffix _j with several joints)."""
    def per_joint(name):
        return [name] if joints == 1 else [f"{name}_{j}" for j in range(joints)]
    return {name: per_joint(name) for name in (
        "master_position_m", "slave_position_m", "master_force_N", "slave_force_N",
        "master_force_actual_N", "slave_force_actual_N")}


def load_stop(path):
    """teleopd's last-stop.csv: its JSON header and columns; the last row must be the stop's cycle."""
    if not os.path.isfile(path):
        raise InputError(f"missing file {path}")
    with open(path, newline="") as f:
        first = f.readline()
        if not first.startswith("# "):
            raise InputError(f"{path}:1: expected the header '# {{\"cause\": ...}}', found {first[:40]!r}")
        try:
            header = json.loads(first[2:])
        except json.JSONDecodeError as e:
            raise InputError(f"{path}:1: the header is not JSON: {e}") from None
        missing = [k for k in STOP_HEADER_KEYS if k not in header]
        if missing:
            raise InputError(f"{path}:1: the header lacks {', '.join(missing)}")
        reader = csv.reader(f)
        names = next(reader, None)
        if not names:
            raise InputError(f"{path}:2: expected the column names")
        joints = int(header["joints"])
        wanted = ["time_s", "cycle", "tank_J", "reclaimed_J", "damper_energy_J", "force_held_cycles",
                  "stop_cause"] + [c for cols in stop_columns(joints).values() for c in cols]
        absent = [c for c in wanted if c not in names]
        if absent:
            raise InputError(f"{path}:2: missing column(s) {', '.join(absent)}")
        held = [c for c in names if c.startswith(("master_held_cycles", "slave_held_cycles"))]
        data = {c: [] for c in wanted + held}
        for lineno, row in enumerate(reader, start=3):
            if len(row) != len(names):
                raise InputError(f"{path}:{lineno}: {len(row)} fields, expected {len(names)}")
            for c in data:
                v = row[names.index(c)]
                if c == "stop_cause":
                    data[c].append(v)
                    continue
                try:
                    data[c].append(float(v) if v != "" else math.nan)
                except ValueError:
                    raise InputError(f"{path}:{lineno}: {c}: found {v!r}, expected a number") from None
    if not data["time_s"]:
        raise InputError(f"{path}: no rows")
    last_cycle = int(data["cycle"][-1])
    if last_cycle != int(header["cycle"]) or data["stop_cause"][-1] != header["cause"]:
        raise InputError(f"{path}: the last row (cycle {last_cycle}, cause {data['stop_cause'][-1]!r}) is not "
                         f"the stop's (cycle {header['cycle']}, cause {header['cause']!r}): the file was cut")
    return header, data


def plot_stop(plt, stop, path):
    header, d = stop
    t = d["time_s"]
    t_stop = t[-1]
    cols = stop_columns(int(header["joints"]))
    fig, ax = plt.subplots(4, 1, figsize=(12, 11), sharex=True,
                           gridspec_kw={"height_ratios": [3, 3, 3, 1.2]})
    for side, colour in (("master", C_MASTER), ("slave", C_SLAVE)):
        for j, c in enumerate(cols[f"{side}_position_m"]):
            plot(ax[0], t, d[c], color=colour, lw=1, label=f"{side} {j}" if int(header["joints"]) > 1 else side)
        for c, a in zip(cols[f"{side}_force_N"], cols[f"{side}_force_actual_N"]):
            plot(ax[1], t, d[c], color=colour, lw=1, label=f"{side}: commanded")
            plot(ax[1], t, d[a], color=colour, lw=1, ls="--", label=f"{side}: torque actual (0x6077)")
    ax[0].set_ylabel("position (m or rad)")
    ax[1].set_ylabel("torque (N or N·m)")
    for name, colour, label in (("tank_J", "tab:green", "tank"), ("reclaimed_J", "tab:purple", "reclaimed"),
                                ("damper_energy_J", "tab:red", "damper")):
        plot(ax[2], t, d[name], color=colour, lw=1, label=label)
    ax[2].set_ylabel("energy (J)")
    for name in [c for c in d if "held_cycles" in c]:
        plot(ax[3], t, d[name], lw=1, label=name.replace("_held_cycles", ""))
    ax[3].set_ylabel("held cycles")
    ax[3].set_xlabel("time (s, since teleopd's first cycle)")
    where = f" ({header['axis']})" if header.get("axis") else ""
    for a in ax:
        a.axvline(t_stop, color="black", lw=1.2, ls=":")
        style_axes(a)
        a.legend(fontsize=7, loc="upper left")
    ax[0].annotate(f"stop: {header['cause']}{where}", xy=(t_stop, 1.0), xycoords=("data", "axes fraction"),
                   xytext=(-6, -12), textcoords="offset points", ha="right", fontsize=9, color="black")
    fig.suptitle(f"teleopd flight recorder: {header['cause']}{where} at cycle {header['cycle']} "
                 f"(t = {float(header['time_s']):.3f} s), the {int(header['rows'])} cycles before",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------- main

def parse_args(argv):
    p = argparse.ArgumentParser(
        description="Plot teleop-sim fig4/sec5 traces as PNG figures "
                    "(paper Fig. 4, 5, 6 and an energy-balance figure).")
    p.add_argument("--fig4", metavar="DIR", help="output directory of 'teleop-sim fig4'")
    p.add_argument("--sec5", nargs=2, metavar=("NONE_DIR", "COMPENSATED_DIR"),
                   help="output directories of 'teleop-sim sec5 --estimator none' "
                        "and of a compensated run (e.g. --estimator windowed)")
    p.add_argument("--mismatch", metavar="DIR", help="output directory of 'teleop-sim mismatch'")
    p.add_argument("--delay", metavar="DIR", help="output directory of 'teleop-sim delay'")
    p.add_argument("--calibration", metavar="JSON", help="calibration.json of 'teleopd calibrate'")
    p.add_argument("--stop", metavar="CSV", help="last-stop.csv of teleopd (beside its --summary)")
    p.add_argument("--out", metavar="OUTDIR", required=True, help="directory for the PNGs")
    args = p.parse_args(argv)
    if not (args.fig4 or args.sec5 or args.mismatch or args.delay or args.calibration or args.stop):
        p.error("give at least one of --fig4 DIR, --sec5 NONE_DIR COMPENSATED_DIR, --mismatch DIR, "
                "--delay DIR, --calibration JSON, --stop CSV")
    return args


def main(argv=None):
    args = parse_args(argv)
    plt = import_pyplot()
    try:
        os.makedirs(args.out, exist_ok=True)
    except OSError as e:
        fail(f"cannot create output directory {args.out}: {e.strerror}")

    written = []
    try:
        # Read and validate every input before writing anything.
        runs = None
        if args.sec5:
            runs = [load_sec5(d) for d in args.sec5]
            est = [s["estimator"] for _, s in runs]
            if est[0] != "none":
                print(f"plot_figures.py: warning: first --sec5 run ({args.sec5[0]}) has "
                      f"estimator '{est[0]}', expected 'none'", file=sys.stderr)
            if est[1] == "none":
                print(f"plot_figures.py: warning: second --sec5 run ({args.sec5[1]}) has "
                      "estimator 'none', expected a compensating estimator", file=sys.stderr)
        mismatch = load_mismatch(args.mismatch) if args.mismatch else None
        delay = load_delay(args.delay) if args.delay else None
        calibration = load_calibration(args.calibration) if args.calibration else None
        stop = load_stop(args.stop) if args.stop else None
        if args.fig4:
            path = os.path.join(args.out, "fig4.png")
            plot_fig4(plt, args.fig4, path)
            written.append(path)
        if runs:
            path = os.path.join(args.out, "fig5_fig6.png")
            plot_fig5_fig6(plt, runs, path)
            written.append(path)
            path = os.path.join(args.out, "energy.png")
            plot_energy(plt, runs, path)
            written.append(path)
        if mismatch:
            path = os.path.join(args.out, "mismatch.png")
            plot_mismatch(plt, mismatch, path)
            written.append(path)
        if delay:
            path = os.path.join(args.out, "delay.png")
            plot_delay(plt, delay, path)
            written.append(path)
        if calibration:
            path = os.path.join(args.out, "calibration.png")
            plot_calibration(plt, calibration, path)
            written.append(path)
        if stop:
            path = os.path.join(args.out, "last-stop.png")
            plot_stop(plt, stop, path)
            written.append(path)
    except InputError as e:
        fail(str(e))
    except OSError as e:
        fail(f"{e.filename or ''}: {e.strerror}")
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
