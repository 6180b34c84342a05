"""Constant velocity against the fitted mean prediction on recorded people, leave-one-scene-out.

For each shipped scene (eth, hotel, zara1): the people are detected every 0.25 s
(0.1 m noise, 5 % misses) and tracked by sqpnav's tracker; every confirmed track
matched to a true person is predicted 10 steps (2.5 s) ahead. The fitted models
(:func:`sqpnav.prediction.fitted.fit_motion`) are fitted on the OTHER two scenes:

- ``cv``: constant velocity from the track estimate;
- ``fit:velocity``: only the velocity weight fitted per step (shrinks a noisy velocity);
- ``fit:+accel``: and the acceleration along / across the walking direction;
- ``fit:+social``: and the social-force-style repulsion (the full model);

ADE (mean displacement error over 0.25 … 2.5 s) and FDE (at 2.5 s) [m]; and the
calibration, at δ = 0.01 and 0.001, of the full model's prediction with its own
residual noise fit (``recorded_step_noise(mean="fitted")`` equivalent, on the other
scenes) without and with the online conformal scale: the empirical tail frequency
per horizon step (calibrated: δ).

    python benchmarks/bench_prediction.py [--json out.json] [--markdown table.md]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from sqpnav.prediction.calibration import fit_step_noise, tail_frequency
from sqpnav.prediction.fitted import FEATURE_NAMES, displacement_error, fit_motion
from sqpnav.sim.calibrated import motion_errors, online_calibration_run, scene_prediction_errors
from sqpnav.sim.recorded import BUILTIN_SCENES, load_scene

DT, HORIZON = 0.25, 10
ABLATIONS = {"fit:velocity": 1, "fit:+accel": 3, "fit:+social": 4}


def main(argv: list[str] | None = None) -> int:
    """Print the ADE/FDE and calibration tables; exit 1 if the full model's online tail > 0.015."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--json", default=None)
    p.add_argument("--markdown", default=None)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    data = {s: scene_prediction_errors(load_scene(s, DT), HORIZON) for s in BUILTIN_SCENES}
    report: dict = {"dt": DT, "horizon": HORIZON, "features": FEATURE_NAMES, "scenes": {}}
    ade_lines = ["| scene | predictions | " + " | ".join(["cv", *ABLATIONS]) + " |"]
    ade_lines.append("| --- | --- |" + " --- |" * (1 + len(ABLATIONS)))
    cal_lines: list[str] = []
    worst = 0.0
    pooled: dict[str, list[np.ndarray]] = {k: [] for k in ["cv", *ABLATIONS]}
    for scene in BUILTIN_SCENES:
        train = [data[s] for s in BUILTIN_SCENES if s != scene]
        feats = np.concatenate([pe.features for pe in train])
        disps = np.concatenate([pe.displacements for pe in train])
        test = data[scene]
        errors = {"cv": test.errors}
        full = None
        for name, k in ABLATIONS.items():
            f = feats.copy()
            f[:, k:] = 0.0  # drop the later features: their weights fit to the CV prior
            model = fit_motion(f, disps, DT)
            ft = test.features.copy()
            ft[:, k:] = 0.0
            pred = np.einsum("lf,sfd->sld", model.coefficients, ft)
            errors[name] = test.displacements - pred
            full = model
        assert full is not None
        cells = []
        scene_report: dict = {"predictions": int(test.errors.shape[0]), "ade_fde": {}}
        for name, e in errors.items():
            ade, fde = displacement_error(e)
            scene_report["ade_fde"][name] = [ade, fde]
            pooled[name].append(e)
            cells.append(f"{ade:.3f} / {fde:.3f}")
        ade_lines.append(f"| {scene} | {test.errors.shape[0]} | " + " | ".join(cells) + " |")
        # calibration of the full model: residual fit on the other scenes, then online
        noise = fit_step_noise(
            np.concatenate([motion_errors(pe, full) for pe in train]),
            np.concatenate([pe.velocities for pe in train]),
            DT,
            tail_delta=0.01,
        )
        r = 0.1**2 * np.eye(2)
        e_on, c_on, scales = online_calibration_run(
            load_scene(scene, DT), noise, full, horizon=HORIZON
        )
        rows = {}
        for d in (0.01, 0.001):
            fit_tail = tail_frequency(
                errors["fit:+social"],
                noise.covariances(test.velocities) + r,
                d,
                np.random.default_rng(0),
            )
            on_tail = tail_frequency(e_on, c_on, d, np.random.default_rng(0))
            rows[f"fitted mean, fit, δ = {d:g}"] = fit_tail.tolist()
            rows[f"fitted mean, fit+online, δ = {d:g}"] = on_tail.tolist()
            if d == 0.01:
                worst = max(worst, float(np.nanmax(on_tail[1:])))
        scene_report["coefficients"] = full.coefficients.tolist()
        scene_report["tail"] = rows
        scene_report["online_scales"] = scales.tolist()
        scene_report["ade_fde_online"] = list(displacement_error(e_on))
        report["scenes"][scene] = scene_report
        steps = " | ".join(f"{(k * DT):.2f} s" for k in range(1, HORIZON + 1))
        cal_lines.append(
            f"\n**{scene}** (fitted on {', '.join(s for s in BUILTIN_SCENES if s != scene)})\n"
        )
        cal_lines.append(f"| model, δ | {steps} |")
        cal_lines.append("| --- |" + " --- |" * HORIZON)
        for key, f in rows.items():
            cal_lines.append(f"| {key} | " + " | ".join(f"{x:.4f}" for x in f[1:]) + " |")
    cells = []
    for es in pooled.values():
        ade, fde = displacement_error(np.concatenate(es))
        cells.append(f"{ade:.3f} / {fde:.3f}")
    n_all = sum(data[s].errors.shape[0] for s in BUILTIN_SCENES)
    ade_lines.append(f"| pooled | {n_all} | " + " | ".join(cells) + " |")
    text = "ADE / FDE [m], leave-one-scene-out:\n\n" + "\n".join(ade_lines)
    text += "\n\nCalibration of the full fitted model:\n" + "\n".join(cal_lines)
    print(text)
    print(
        f"\nworst fitted-mean fit+online tail at δ=0.01: {worst:.4f}; "
        f"{time.perf_counter() - t0:.0f} s"
    )
    report["worst_online_tail_at_0.01"] = worst
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=1)
    if args.markdown:
        with open(args.markdown, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    return 0 if worst <= 0.015 else 1


if __name__ == "__main__":
    sys.exit(main())
