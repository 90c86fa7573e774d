"""`segdrop experiments --vessel` (`make experiments-vessel`): the thesis's three experiment sets simulated inside
their 9 × 9 cm vessel (`experiment.vessel.simulate`, the surface method's walls — under Stokesian dynamics their
reflected far field, `model.stokesian.layer`), each beside its unbounded twin of the same seed, under the rules fixed
in `studies.laboratory` (VESSEL_MODELS, VESSEL_SEEDS, VESSEL_FIELDS, DUCT_K) before the runs → docs/experiments-vessel.md.

What it answers: docs/experiments.md corrects the unbounded droplets afterwards by Haberman & Sayre's factor of a
rigid sphere of the droplet's size in a cylinder of the vessel's width; here the vessel is in the run, so the
correction is measured — per model, as U_vessel / U_unbounded — and the measured ratios are judged again, in the
vessel, by the same rule (`laboratory.verdicts`)."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

__all__ = ["build_vessel", "duct_factors", "vessel_effect"]


def duct_factors(k: float, ratio_unbounded: float) -> dict:
    """The first-order wall factors of a body of radius a = k × the half-width on a square duct's axis: a rigid
    sphere 1 − DUCT_K k; a Hadamard–Rybczynski drop of the liquid's viscosity 1 − (5/6) DUCT_K k; and the body
    that falls at ``ratio_unbounded`` × eq. 2.9's speed under the same total force, 1 − (5/6) DUCT_K k /
    ratio_unbounded (the first reflection is −DUCT_K k × F/(6πμa) whatever the body; only its unbounded speed
    differs)."""
    from .laboratory import DUCT_K

    return {"rigid": 1.0 - DUCT_K * k, "drop": 1.0 - (5.0 / 6.0) * DUCT_K * k,
            "own": 1.0 - (5.0 / 6.0) * DUCT_K * k / ratio_unbounded}


def vessel_effect(unbounded: list, vessel: list) -> dict:
    """Per seed pair (same seed, `laboratory.LabSeries` each): the time-averaged ratios after SKIP_FRACTION
    (no wall factor) and their quotient; mean and standard error of the quotient over the pairs."""
    from .laboratory import summarise

    free = [summarise([s], 1.0)["ratio_mean"] for s in unbounded]
    walled = [summarise([s], 1.0)["ratio_mean"] for s in vessel]
    effect = np.array(walled) / np.array(free)
    sem = float(np.std(effect, ddof=1) / np.sqrt(len(effect))) if len(effect) > 1 else float("nan")
    return {"free": free, "walled": walled, "effect": effect, "mean": float(effect.mean()), "sem": sem}


def build_vessel(out: Path, runs_dir: Path, seeds: int | None = None, stream=None, say=print) -> Path:
    """Run VESSEL_MODELS on every set, unbounded and in the vessel, VESSEL_SEEDS seeds → docs/experiments-vessel.md."""
    from ..inputs.physical import parse_quantity, wall_factor
    from ..inputs.sweep import load_sweep
    from .laboratory import MODELS, SETS, VESSEL_FIELDS, VESSEL_MODELS, VESSEL_SEEDS, config_path, summarise
    from .laboratory_report import _slug, _variant, run_variant

    started = time.perf_counter()
    seeds = seeds or VESSEL_SEEDS
    rows, experiments = {}, {}
    for name in SETS:
        sweep = load_sweep(config_path(name))
        experiments[name] = sweep.experiment
        for model in VESSEL_MODELS:
            # the unbounded twin is docs/experiments.md's own run (same sweep name, case and seed: reused)
            free = _variant(sweep, f"{name}-{_slug(model)}", MODELS[model], seeds)
            walled = _variant(sweep, f"{name}-{_slug(model)}-vessel", MODELS[model], seeds, vessel=VESSEL_FIELDS)
            say(f"{name}, {model}: {seeds} seed(s), unbounded and in the vessel")
            try:
                unbounded = run_variant(free, runs_dir, stream)
                inside = run_variant(walled, runs_dir, stream)
            except RuntimeError as exc:  # a model that cannot run it is a result too: reported
                rows[name, model] = {"error": str(exc).split(": ", 1)[-1]}
                continue
            result = vessel_effect(unbounded, inside)
            result["summary"] = summarise(inside, 1.0)  # in the vessel: no factor on top
            result["wall_free"] = float(np.mean([s.wall for s in unbounded]))
            result["wall_vessel"] = float(np.mean([s.wall for s in inside]))
            rows[name, model] = result
    k_of = {name: parse_quantity(e.droplet_diameter, "length", "")[0] / parse_quantity(e.vessel.width, "length", "")[0]
            for name, e in experiments.items()}
    hs_of = {name: wall_factor(e) for name, e in experiments.items()}
    text = vessel_report(rows, k_of, hs_of, seeds, time.perf_counter() - started)
    path = Path(out) / "docs" / "experiments-vessel.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def vessel_report(rows: dict, k_of: dict, hs_of: dict, seeds: int, seconds: float) -> str:
    """docs/experiments-vessel.md from the rows of `build_vessel` ((set, model) → `vessel_effect` or an error), each
    set's k = L/W and Haberman–Sayre factor."""
    from ..io.provenance import machine_description
    from .laboratory import DUCT_K, SETS, VESSEL_MODELS, verdicts

    lines = ["# The thesis's experiments inside their vessel", "",
             f"Generated by `make experiments-vessel` (`segdrop experiments --vessel`); {machine_description()}, "
             f"{seconds / 60:.1f} min for this build (finished runs are reused; each run's own wall time is in the "
             "tables). Rules, fixed in `segdrop/studies/laboratory.py` (VESSEL_*) before the runs: the models "
             f"{', '.join(VESSEL_MODELS)}, each with its defaults, {seeds} seeds — the first seeds of "
             "docs/experiments.md's unbounded runs, so each vessel run starts from the same particles as its "
             "unbounded twin —; the thesis's 9 × 9 cm vessel filled to 28 cm (§5.1) as a closed box "
             "(`experiment.vessel: {simulate: true, height: 28 cm}`; the free surface taken as a no-slip lid), the "
             "droplet's centre released 4 cm (about 10 L) below the surface, 11 L from the side walls; over their filmed durations the droplets fall 30–55 L of the 67–76 L depth, so the fastest (set 3) ends near the floor. Under Stokesian "
             "dynamics the vessel is the surface method's reflection of the far field, the resistance problem's "
             "ambient flow (docs/decisions.md, \"Walls\"); the far-field models carry it in their velocity.", "",
             "## The vessel effect: U in the vessel over U unbounded", "",
             "Each seed's time-averaged ratio U_d/(2.9) after the first 10% of the run (the rule of docs/experiments.md, "
             "no wall factor applied) in the vessel over its unbounded twin's; mean ± standard error over the seed "
             "pairs. Beside it: Haberman & Sayre's factor (a rigid sphere of the droplet's diameter in a cylinder of "
             "the vessel's width — what docs/experiments.md applies), and the first-order factors on a square duct's "
             f"axis (k = L/W; DUCT_K = {DUCT_K}, Happel & Brenner): a rigid sphere 1 − DUCT_K k, a drop of the "
             "liquid's viscosity 1 − (5/6) DUCT_K k, and a body falling at the model's own unbounded speed under the "
             "same force, 1 − (5/6) DUCT_K k / ratio (the first reflection does not depend on the body, only its "
             "unbounded speed does).", "",
             "| set | k = L/W | model | unbounded ratio | in the vessel | U_vessel / U_unbounded | Haberman–Sayre | "
             "rigid sphere, duct | drop, duct | at its own speed, duct | wall s per run (unbounded, vessel) |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for (name, model), r in rows.items():
        if "error" in r:
            lines.append(f"| {name[-1]} | {k_of[name]:.4f} | {model} | cannot run: {r['error'][:160]} |"
                         + " |" * 7)
            continue
        free = float(np.mean(r["free"]))
        duct = duct_factors(k_of[name], free)
        lines.append(f"| {name[-1]} | {k_of[name]:.4f} | {model} | {free:.3f} | {float(np.mean(r['walled'])):.3f} | "
                     f"{r['mean']:.3f} ± {r['sem']:.3f} | {hs_of[name]:.3f} | {duct['rigid']:.3f} | "
                     f"{duct['drop']:.3f} | {duct['own']:.3f} | {r['wall_free']:.0f}, {r['wall_vessel']:.0f} |")
    lines += ["", "## Fall velocity over eq. 2.9, judged again in the vessel", "",
              "The rule of docs/experiments.md (`laboratory.verdicts`: within the measurement's stated uncertainty), "
              "on the runs in the vessel, no factor applied; beside it the unbounded runs of the same seeds with "
              "Haberman & Sayre's factor, as docs/experiments.md judges them.", "",
              "| set | measured | model | in the vessel | verdict | unbounded × Haberman–Sayre (same seeds) | verdict |",
              "|---|---|---|---|---|---|---|"]
    for (name, model), r in rows.items():
        if "error" in r:
            continue
        m = SETS[name]
        inside = r["summary"]
        corrected = {"ratio_mean": hs_of[name] * float(np.mean(r["free"])), "dominant": inside["dominant"]}
        lines.append(f"| {name[-1]} | {m['ratio']:.2f} ± {m['uncertainty']:.2f} | {model} | "
                     f"{inside['ratio_mean']:.2f} ± {inside['ratio_sd']:.2f} | {verdicts(m, inside)[0]} | "
                     f"{corrected['ratio_mean']:.2f} | {verdicts(m, corrected)[0]} |")
    lines += ["", "## Reading", ""] + _reading(rows, k_of, hs_of) + [""]
    return "\n".join(lines)


def _reading(rows: dict, k_of: dict, hs_of: dict) -> list[str]:
    """The tables in words, from their numbers. A model's vessel effect is read as measured where its standard error
    is below a third of Haberman & Sayre's slowing, (1 − factor)/3; else the seed pairs scatter more than the effect
    (a droplet that disperses: the ratio follows its largest fragment) and it is said so."""
    out = []
    for model in dict.fromkeys(model for _, model in rows):
        done = [(name, r) for (name, m), r in rows.items() if m == model and "error" not in r]
        if not done:
            out.append(f"* {model}: could not run in the vessel.")
            continue
        parts, scattered = [], []
        for name, r in done:
            if not r["sem"] < (1.0 - hs_of[name]) / 3.0:
                scattered.append(f"set {name[-1]} {r['mean']:.2f} ± {r['sem']:.2f}")
                continue
            duct = duct_factors(k_of[name], float(np.mean(r["free"])))
            parts.append(f"set {name[-1]} {r['mean']:.3f} ± {r['sem']:.3f} (Haberman–Sayre {hs_of[name]:.3f}, "
                         f"{(r['mean'] - hs_of[name]) / r['sem']:+.1f} standard errors; at its own speed "
                         f"in the duct {duct['own']:.3f}, {(r['mean'] - duct['own']) / r['sem']:+.1f})")
        text = f"* {model}: "
        if parts:
            text += "the vessel slows the droplet to " + "; ".join(parts) + "."
        if scattered:
            text += (" " if parts else "") + ("Not resolved in " + ", ".join(scattered) + ": the seed pairs scatter "
                     "more than a third of the slowing (the droplet disperses and the ratio follows its largest "
                     "fragment, docs/experiments.md).")
        cost = [r["wall_vessel"] / max(r["wall_free"], 1e-9) for _, r in done]
        text += f" The vessel costs {min(cost):.1f}–{max(cost):.1f}× the unbounded run's wall time."
        out.append(text)
    return out
