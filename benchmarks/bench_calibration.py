"""Calibration table of the predictions of recorded people (ETH/UCY), leave-one-scene-out.

For each shipped scene (eth, hotel, zara1): the people are detected every 0.25 s
(0.1 m noise, 5 % misses, no range limit) and tracked by sqpnav's tracker; every
confirmed track matched to a true person is predicted 10 steps (2.5 s) ahead, and
the table gives, per horizon step, how often the true position lies beyond the
prediction's δ-quantile along a random direction (calibrated: δ). Models:

- ``tracker``: the tracker's own prediction (its state covariance propagated with its
  process noise);
- ``cv_default``: the crowd policy's default model (``CrowdMotionModel``, fitted to
  simulated ORCA humans), ignoring the track covariance;
- ``fit``: :func:`~sqpnav.prediction.calibration.fit_step_noise` on the OTHER two
  scenes (per-step along/across std with a tail factor at δ = 0.01);
- ``fit+online``: the same with the online conformal scale
  (:class:`~sqpnav.sim.calibrated.CalibratedCrowdModel`), learning from detections
  as the scene plays, from scale 1, never seeing the truth.

    python benchmarks/bench_calibration.py [--delta 0.01,0.001] [--json out.json]
        [--markdown table.md] [--scene eth,hotel,zara1]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from sqpnav.prediction.calibration import fit_step_noise, tail_frequency
from sqpnav.sim.adapters import CrowdMotionModel
from sqpnav.sim.calibrated import online_calibration_run, scene_prediction_errors
from sqpnav.sim.policy import Observation
from sqpnav.sim.recorded import BUILTIN_SCENES, load_scene

DT, HORIZON = 0.25, 10


def _cv_default_covariances(pe) -> np.ndarray:
    model = CrowdMotionModel(robot_speed=0.0)
    s = pe.velocities.shape[0]
    obs = Observation(
        time=1.0,
        step=1,
        dt=DT,
        robot_state=np.zeros(3),
        robot_velocity=np.zeros(2),
        robot_radius=0.3,
        v_max=1.0,
        w_max=1.0,
        goal=np.zeros(2),
        human_positions=np.zeros((s, 2)),
        human_velocities=pe.velocities,
        human_radii=np.full(s, 0.3),
    )
    return model(obs, HORIZON, DT).covariances


def _tracker_covariances(pe) -> np.ndarray:
    from sqpnav.prediction import GaussianPrediction
    from sqpnav.tracking import Tracker

    q = Tracker(dt=DT, measurement_std=0.1).filter.transition(DT)[1]
    s = pe.velocities.shape[0]
    states = np.hstack([np.zeros((s, 2)), pe.velocities])
    return GaussianPrediction.constant_velocity(
        states, pe.track_covariances, np.full(s, 0.3), HORIZON, DT, process_noise=q
    ).covariances


def main(argv: list[str] | None = None) -> int:
    """Run the table; exit 1 when fit+online exceeds 1.5 δ at δ = 0.01 anywhere."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--delta", default="0.05,0.01,0.001")
    p.add_argument("--scene", default=",".join(BUILTIN_SCENES))
    p.add_argument("--json", default=None)
    p.add_argument("--markdown", default=None)
    args = p.parse_args(argv)
    deltas = [float(x) for x in args.delta.split(",")]
    scenes = [s for s in args.scene.split(",") if s]
    t0 = time.perf_counter()
    errors = {s: scene_prediction_errors(load_scene(s, DT), HORIZON) for s in BUILTIN_SCENES}
    report: dict = {"deltas": deltas, "dt": DT, "horizon": HORIZON, "scenes": {}}
    lines = []
    worst = 0.0
    for scene in scenes:
        train = [s for s in BUILTIN_SCENES if s != scene]
        noise = fit_step_noise(
            np.concatenate([errors[s].errors for s in train]),
            np.concatenate([errors[s].velocities for s in train]),
            DT,
            tail_delta=0.01,
        )
        pe = errors[scene]
        e_on, c_on, scales = online_calibration_run(load_scene(scene, DT), noise, horizon=HORIZON)
        r = 0.1**2 * np.eye(2)
        models = {
            "tracker": (pe.errors, _tracker_covariances(pe)),
            "cv_default": (pe.errors, _cv_default_covariances(pe)),
            "fit": (pe.errors, noise.covariances(pe.velocities) + r),
            "fit+online": (e_on, c_on),
        }
        rows = {}
        for name, (e, c) in models.items():
            for d in deltas:
                f = tail_frequency(e, c, d, np.random.default_rng(0))
                rows[f"{name}@{d:g}"] = f.tolist()
                if name == "fit+online" and d == 0.01:
                    worst = max(worst, float(np.nanmax(f[1:])))
        rms = np.sqrt(np.nanmean(np.sum(pe.errors**2, axis=-1), axis=0))
        report["scenes"][scene] = {
            "predictions": int(pe.errors.shape[0]),
            "rms_error": rms.tolist(),
            "fit_along": noise.along.tolist(),
            "fit_cross": noise.cross.tolist(),
            "online_scales": scales.tolist(),
            "tail": rows,
        }
        steps = " | ".join(f"{(k * DT):.2f}" for k in range(1, HORIZON + 1))
        lines.append(
            f"\n**{scene}** ({pe.errors.shape[0]} predictions, fit on {', '.join(train)})\n"
        )
        lines.append(f"| model @ δ | {steps} |")
        lines.append("| --- |" + " --- |" * HORIZON)
        for key, f in rows.items():
            lines.append(f"| {key} | " + " | ".join(f"{x:.4f}" for x in f[1:]) + " |")
        lines.append("| online scale s_ℓ | " + " | ".join(f"{x:.2f}" for x in scales[1:]) + " |")
    text = "\n".join(lines)
    print(text)
    print(f"\nworst fit+online tail at δ=0.01: {worst:.4f}; {time.perf_counter() - t0:.0f} s")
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
