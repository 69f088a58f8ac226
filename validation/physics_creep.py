"""How far objects creep without MuJoCo's no-slip solver, against how many contacts carry them.

Backs ``ValidationConfig.noslip_max_contacts``: the no-slip solver (``noslip_iterations``) works
on a dense matrix of every constraint row, so an object resting on hundreds of contacts (the
library's hat: 115 of its 339 collision pieces touch a table, 4 contacts each) costs tens of
milliseconds a step with it. Without it, soft contacts let a loaded object creep; the creep is
shared out over the contacts, so it shrinks as they multiply.

For each library object (``--objects``) on a 1.2 m square table tilted by each of ``--tilts``
degrees (gravity turned, the table level), the object is released 0.5 mm above the table, let
rest 0.3 s, then held ``--hold`` s; printed per row are the contacts, the hold drift (mm) and
the cost (ms per step) three ways, all through the protocol's own stepping
(``afford_sim.validation.settle._MujocoEngine.step``):

- ``never``: ``noslip_max_contacts=0`` (no no-slip solver while touching);
- ``rule``: the shipped ``ValidationConfig`` (no-slip while at most 64 contacts);
- ``always``: ``noslip_max_contacts`` huge (the behaviour before 2026-12-18), held only
  ``--always-steps`` steps for objects over 64 contacts (its cost, not its drift, is the point
  there; its drift is printed as ``-``).

Also printed: ``drift * contacts / tan(tilt)`` of the ``never`` rows (mm * contacts), the
constant of the creep law the config's documentation quotes. The last line is one JSON object.

Usage::

    python validation/physics_creep.py [--objects crackers-box laptop book hat] [--tilts 5 15 25]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import replace

import numpy as np

from afford_sim.scenes import build_object
from afford_sim.scenes.rooms.assembly import box_vertices
from afford_sim.validation import build_physics_scene
from afford_sim.validation.config import ValidationConfig
from afford_sim.validation.settle import _MujocoEngine, apply_options

TABLE = {"table_0/0": box_vertices([-0.6, -0.6, -0.05], [0.6, 0.6, 0.0])}


def hold_drift(physics: object, config: ValidationConfig, tilt_deg: float,
               rest_steps: int, hold_steps: int) -> tuple[int, float, float]:
    """Rest, then hold on the table tilted by turning gravity; (contacts, drift m, s per step).

    The object is released 0.5 mm above the table and stepped by the protocol's own stepping
    (``_MujocoEngine.step``, so ``config.noslip_max_contacts`` applies); gravity is restored.
    """
    model, data = physics.model, physics.data  # type: ignore[attr-defined]
    apply_options(model, config)
    a = math.radians(tilt_deg)
    model.opt.gravity[:] = [9.81 * math.sin(a), 0.0, -9.81 * math.cos(a)]
    try:
        engine = _MujocoEngine(physics, config)  # type: ignore[arg-type]
        T = np.eye(4)
        T[2, 3] = -float(physics.points_object[:, 2].min()) + 0.0005  # type: ignore[attr-defined]
        engine.set_pose(T)
        engine.step(rest_steps)
        p0 = np.array(data.qpos[:3])
        t0 = time.perf_counter()
        engine.step(hold_steps)
        dt = (time.perf_counter() - t0) / hold_steps
        return int(data.ncon), float(np.linalg.norm(data.qpos[:3] - p0)), dt
    finally:
        model.opt.gravity[:] = [0.0, 0.0, -9.81]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--objects", nargs="+", default=["crackers-box", "laptop", "book", "hat"])
    ap.add_argument("--tilts", nargs="+", type=float, default=[5.0, 15.0, 25.0])
    ap.add_argument("--hold", type=float, default=2.0, help="hold time, s (the protocol's: 2)")
    ap.add_argument("--always-steps", type=int, default=50,
                    help="steps timed with the no-slip solver always on, above 64 contacts")
    args = ap.parse_args()

    base = ValidationConfig()
    modes = {"never": replace(base, noslip_max_contacts=0), "rule": base,
             "always": replace(base, noslip_max_contacts=10**9)}
    rest, hold = base.steps(0.3), base.steps(args.hold)
    rows = []
    print(f"{'object':14s} {'pieces':>6s} {'tilt':>5s} {'contacts':>8s} | drift mm: never / rule / "
          "always | ms/step: never / rule / always | drift*contacts/tan")
    for name in args.objects:
        physics = build_physics_scene(TABLE, build_object(name))
        pieces = physics.model.ngeom - physics.n_scene_geoms
        for tilt in args.tilts:
            row: dict[str, object] = {"object": name, "pieces": int(pieces), "tilt_deg": tilt}
            for mode, cfg in modes.items():
                n_hold = hold
                if mode == "always" and row.get("contacts", 0) > base.noslip_max_contacts:  # type: ignore[operator]
                    n_hold = args.always_steps
                ncon, drift, dt = hold_drift(physics, cfg, tilt, rest, n_hold)
                row.setdefault("contacts", ncon)
                row[f"drift_mm_{mode}"] = drift * 1e3 if n_hold == hold else None
                row[f"ms_per_step_{mode}"] = dt * 1e3
            law = row["drift_mm_never"] * row["contacts"] / math.tan(math.radians(tilt))  # type: ignore[operator]
            row["creep_constant_mm"] = law
            rows.append(row)

            def f(v: object) -> str:
                return "-" if v is None else f"{v:.4f}"

            print(f"{name:14s} {pieces:6d} {tilt:5.0f} {row['contacts']:8d} | "
                  f"{f(row['drift_mm_never'])} / {f(row['drift_mm_rule'])} / "
                  f"{f(row['drift_mm_always'])} | "
                  f"{row['ms_per_step_never']:.2f} / {row['ms_per_step_rule']:.2f} / "
                  f"{row['ms_per_step_always']:.2f} | {law:.1f}", flush=True)
    print(json.dumps({"noslip_max_contacts": base.noslip_max_contacts,
                      "max_hold_translation_m": base.max_hold_translation_m, "rows": rows}))


if __name__ == "__main__":
    main()
