"""The bench's files: CSV, JSON, PNG plot and (table1) a Markdown table ready for docs/bench.md.

Documented in docs/bench.md. Files are named ``chahan-table1.*`` and ``chahan-scale.*``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from chahan.bench import thesis
from chahan.bench.machine import summary_line

__all__ = ["TABLE1_COLUMNS", "SCALE_COLUMNS", "write_table1", "write_scale", "table1_text", "scale_text",
           "table1_markdown"]

TABLE1_COLUMNS = (
    "rings", "vertices", "thesis_vertices",
    "surface_particles", "thesis_surface_particles",
    "surface_particles_in_contact_tests_mean", "particles_in_contact_tests_mean",
    "particles_in_contact_tests_mean_with_lumps", "thesis_in_contact_test",
    "lumps_mean", "lumps_min", "lumps_max", "lumps_zero_fraction",
    "steps_per_s_median", "steps_per_s_min", "steps_per_s_max",
    "fps_median", "fps_min", "fps_max", "thesis_fps", "frame_ms_median",
)
SCALE_COLUMNS = ("part", "model", "threads", "rings", "vertices", "spheres",
                 "steps_per_s_median", "steps_per_s_min", "steps_per_s_max", "ms_per_step_median", "lumps_mean")


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    return v


def table1_csv_rows(result) -> list[dict]:
    out = []
    for r in result["rows"]:
        t = r["thesis"] or {}
        fps = r.get("fps") or {}
        out.append({
            "rings": r["rings"], "vertices": r["vertices"], "thesis_vertices": t.get("vertices"),
            "surface_particles": round(r["surface_particles_mean"]),
            "thesis_surface_particles": t.get("surface_particles"),
            "surface_particles_in_contact_tests_mean": r["surface_particles_in_contact_tests_mean"],
            "particles_in_contact_tests_mean": r["particles_in_contact_tests_mean"],
            "particles_in_contact_tests_mean_with_lumps": r["particles_in_contact_tests_mean_with_lumps"],
            "thesis_in_contact_test": t.get("in_contact_test"),
            "lumps_mean": r["lumps_mean"], "lumps_min": r["lumps_min"], "lumps_max": r["lumps_max"],
            "lumps_zero_fraction": r["lumps_zero_fraction"],
            "steps_per_s_median": r["steps_per_s"]["median"], "steps_per_s_min": r["steps_per_s"]["min"],
            "steps_per_s_max": r["steps_per_s"]["max"],
            "fps_median": fps.get("median"), "fps_min": fps.get("min"), "fps_max": fps.get("max"),
            "thesis_fps": t.get("fps"), "frame_ms_median": r.get("frame_ms_median"),
        })
    return out


def scale_csv_rows(result) -> list[dict]:
    out = []
    for r in result["models"]:
        s = r["steps_per_s"]
        out.append({"part": "model", "model": r["model"], "threads": result["machine"]["threads"],
                    "rings": r["rings"], "vertices": r["vertices"], "spheres": None,
                    "steps_per_s_median": s["median"], "steps_per_s_min": s["min"], "steps_per_s_max": s["max"],
                    "ms_per_step_median": 1e3 / s["median"], "lumps_mean": r["lumps_mean"]})
    for r in result["engine"]:
        s = r["steps_per_s"]
        out.append({"part": "engine", "model": None, "threads": r["threads"], "rings": None, "vertices": None,
                    "spheres": r["spheres"], "steps_per_s_median": s["median"], "steps_per_s_min": s["min"],
                    "steps_per_s_max": s["max"], "ms_per_step_median": 1e3 / s["median"], "lumps_mean": None})
    return out


def _write_csv(path: Path, columns, rows) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(columns))
        w.writeheader()
        for row in rows:
            w.writerow({k: _fmt(row.get(k)) for k in columns})


def _write_json(path: Path, result) -> None:
    path.write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")


# --- text ---------------------------------------------------------------------------------
def table1_text(result) -> str:
    has_fps = any(r.get("fps") for r in result["rows"])
    head = (f"{'n':>3} {'vertices':>8} {'(thesis)':>8} {'surface':>8} {'(thesis)':>8} "
            f"{'surf.in test':>12} {'all in test':>11} {'(thesis)':>8} {'lumps':>6} "
            f"{'steps/s median (min-max)':>26}" + (f" {'FPS drawn':>20} {'(thesis)':>8}" if has_fps else ""))
    lines = [head]
    for r in result["rows"]:
        t = r["thesis"] or {}
        line = (f"{r['rings']:>3} {r['vertices']:>8} {t.get('vertices', ''):>8} {r['surface_particles_mean']:>8.0f} "
                f"{t.get('surface_particles', ''):>8} {r['surface_particles_in_contact_tests_mean']:>12.0f} "
                f"{r['particles_in_contact_tests_mean']:>11.0f} {t.get('in_contact_test', ''):>8} "
                f"{r['lumps_mean']:>6.1f} {_spread_text(r['steps_per_s']):>26}")
        if has_fps:
            line += f" {_spread_text(r['fps'], 1):>20} {t.get('fps', ''):>8}"
        lines.append(line)
    threads = result["machine"]["threads"]
    for g in result["goals"]:
        lines.append(f"goal: >= {g['goal_steps_per_s']:.0f} steps/s at {g['vertices']} vertices "
                     f"({threads} thread{'' if threads == 1 else 's'}): {g['steps_per_s']:.0f}, "
                     f"{'met' if g['met'] else 'NOT met'}")
    return "\n".join(lines)


def _spread_text(d, digits: int = 0) -> str:
    return f"{d['median']:.{digits}f} ({d['min']:.{digits}f}-{d['max']:.{digits}f})"


def scale_text(result) -> str:
    lines = [f"{'model':15s} {'n':>3} {'vertices':>8} {'steps/s median (min-max)':>26} {'ms/step':>8} {'lumps':>6}"]
    for r in result["models"]:
        lines.append(f"{r['model']:15s} {r['rings']:>3} {r['vertices']:>8} {_spread_text(r['steps_per_s']):>26} "
                     f"{1e3 / r['steps_per_s']['median']:>8.3f} {r['lumps_mean']:>6.1f}")
    if result["engine"]:
        lines.append(f"{'engine spheres':>15} {'threads':>7} {'contacts':>9} {'steps/s median (min-max)':>26} "
                     f"{'ms/step':>8}")
        for r in result["engine"]:
            lines.append(f"{r['spheres']:>15} {r['threads']:>7} {r['contacts']:>9} "
                         f"{_spread_text(r['steps_per_s'], 1):>26} {1e3 / r['steps_per_s']['median']:>8.2f}")
    for model, f in result["fits"]["models"].items():
        parts = [f"{name} {fit['exponent']:.2f} ({int(min(fit['sizes']))}-{int(max(fit['sizes']))} vertices)"
                 for name, fit in f.items() if fit]
        lines.append(f"fit cost ~ vertices^p, {model}: " + ", ".join(parts))
    for threads, fit in result["fits"]["engine"].items():
        if fit:
            lines.append(f"fit cost ~ spheres^p, engine, {threads} thread(s): {fit['exponent']:.2f}")
    return "\n".join(lines)


def table1_markdown(result) -> str:
    """docs/bench.md's Table 1 reproduction: measured beside the thesis's, with date, machine, command."""
    m = result["machine"]
    has_fps = any(r.get("fps") for r in result["rows"])
    lines = [
        f"Measured {m['date'][:10]} with `{result['command']}` on {summary_line(m)}.",
        "",
        "| vertices (thesis) | surface particles (thesis) | in contact tests, mean: all / surface (thesis) "
        "| lumps, mean | steps/s (no drawing) |" + (" FPS drawn, 1280x720 (thesis) |" if has_fps else ""),
        "|---:|---:|---:|---:|---:|" + ("---:|" if has_fps else ""),
    ]
    for r in result["rows"]:
        t = r["thesis"] or {}
        line = (f"| {r['vertices']} ({t.get('vertices', '-')}) | {r['surface_particles_mean']:.0f} "
                f"({t.get('surface_particles', '-')}) | {r['particles_in_contact_tests_mean']:.0f} / "
                f"{r['surface_particles_in_contact_tests_mean']:.0f} ({t.get('in_contact_test', '-')}) | "
                f"{r['lumps_mean']:.1f} | {r['steps_per_s']['median']:.0f} |")
        if has_fps:
            line += f" {r['fps']['median']:.1f} ({t.get('fps', '-')}) |"
        lines.append(line)
    return "\n".join(lines) + "\n"


# --- plots --------------------------------------------------------------------------------
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _errbar(ax, x, spreads, **kw):
    med = np.array([s["median"] for s in spreads])
    lo = med - np.array([s["min"] for s in spreads])
    hi = np.array([s["max"] for s in spreads]) - med
    return ax.errorbar(x, med, yerr=[lo, hi], capsize=3, marker="o", **kw)


def plot_table1(result, path: Path) -> None:
    plt = _pyplot()
    rows = result["rows"]
    v = [r["vertices"] for r in rows]
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(15, 4.6))
    _errbar(a, v, [r["steps_per_s"] for r in rows], label=f"{result['plan']['model']}, measured")
    for vert, goal in thesis.GOALS.items():
        a.plot([vert], [goal], marker="v", color="crimson", linestyle="none", markersize=9,
               label="goal (single thread)" if vert == min(thesis.GOALS) else None)
    a.set(xlabel="vertices", ylabel="model steps / s (no drawing)", title="simulation speed", yscale="log")
    a.legend()
    if any(r.get("fps") for r in rows):
        _errbar(b, v, [r["fps"] for r in rows], label="measured: 1 step + 1 frame 1280x720 headless")
    tv = [t.vertices for t in thesis.TABLE1]
    b.plot(tv, [t.fps for t in thesis.TABLE1], marker="s", color="black", label="thesis Table 1 (capped at 20)")
    b.axhline(thesis.FPS_CAP, color="grey", linestyle=":", linewidth=1)
    b.set(xlabel="vertices", ylabel="frames / s", title="with drawing", ylim=(0, None))
    b.legend(loc="lower left", fontsize=8)
    c.plot(v, [r["particles_in_contact_tests_mean"] for r in rows], marker="o",
           label="measured: all particles in contact tests")
    c.plot(v, [r["surface_particles_in_contact_tests_mean"] for r in rows], marker="^",
           label="measured: surface particles in tests")
    c.plot(v, [r["surface_particles_mean"] for r in rows], marker="o", linestyle="--", label="measured: surface particles")
    c.plot(tv, [t.in_contact_test for t in thesis.TABLE1], marker="s", color="black", label="thesis: in contact test")
    c.plot(tv, [t.surface_particles for t in thesis.TABLE1], marker="s", color="black", linestyle="--",
           label="thesis: surface particles")
    c.set(xlabel="vertices", ylabel="particles", title="particles (mean over the window)")
    c.legend(fontsize=8)
    m = result["machine"]
    fig.suptitle(f"chahan bench table1 - {m['cpu']}, {m['threads']} thread(s), {m['date'][:10]}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_scale(result, path: Path) -> None:
    plt = _pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.8))
    for model, fit in result["fits"]["models"].items():
        rows = [r for r in result["models"] if r["model"] == model]
        v = np.array([r["vertices"] for r in rows], dtype=float)
        ms = 1e3 / np.array([r["steps_per_s"]["median"] for r in rows])
        label = model
        best = fit.get("large") or fit.get("all")
        if best:
            label += f" (p = {best['exponent']:.2f})"
        line, = a.plot(v, ms, marker="o", label=label)
        if best:
            xs = np.array(best["sizes"])
            a.plot(xs, 1e3 * best["coefficient"] * xs ** best["exponent"], color=line.get_color(),
                   linestyle=":", linewidth=1)
    a.set(xscale="log", yscale="log", xlabel="vertices", ylabel="ms per model step",
          title="models: cost of a step (dotted: power-law fit)")
    a.legend(fontsize=8)
    for threads, fit in result["fits"]["engine"].items():
        rows = [r for r in result["engine"] if str(r["threads"]) == threads]
        s = np.array([r["spheres"] for r in rows], dtype=float)
        ms = 1e3 / np.array([r["steps_per_s"]["median"] for r in rows])
        label = f"{threads} thread(s)" + (f" (p = {fit['exponent']:.2f})" if fit else "")
        b.plot(s, ms, marker="o", label=label)
    if result["engine"]:
        b.set(xscale="log", yscale="log")
    b.set(xlabel="spheres", ylabel="ms per integration step", title="particle engine alone (settled box)")
    b.legend(fontsize=8)
    m = result["machine"]
    fig.suptitle(f"chahan bench scale - {m['cpu']}, {m['date'][:10]}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# --- all files ----------------------------------------------------------------------------
def write_table1(result, out_dir: Path) -> list[Path]:
    stem = out_dir / "chahan-table1"
    paths = [stem.with_suffix(s) for s in (".csv", ".json", ".png", ".md")]
    _write_csv(paths[0], TABLE1_COLUMNS, table1_csv_rows(result))
    _write_json(paths[1], result)
    plot_table1(result, paths[2])
    paths[3].write_text(table1_markdown(result), encoding="utf-8")
    return paths


def write_scale(result, out_dir: Path) -> list[Path]:
    stem = out_dir / "chahan-scale"
    paths = [stem.with_suffix(s) for s in (".csv", ".json", ".png")]
    _write_csv(paths[0], SCALE_COLUMNS, scale_csv_rows(result))
    _write_json(paths[1], result)
    plot_scale(result, paths[2])
    return paths
