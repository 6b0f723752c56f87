"""Plan one cycle on a real scene with the trajectory-tree planner, draw it, then drive the
scene in closed loop and print the safety, progress and comfort metrics.

    PYTHONPATH=build/python python3 examples/plan_and_simulate.py ../shared/data/av2/<scenario> out/
"""
import pathlib
import sys

import cogdrive

scene = cogdrive.load_scenario(sys.argv[1])
out = pathlib.Path(sys.argv[2] if len(sys.argv) > 2 else ".")
out.mkdir(parents=True, exist_ok=True)
model = cogdrive.Predictor("cogdrive")
options = cogdrive.PlannerOptions()
options.time_budget_s, options.work_budget_qp_iterations = 0.0, 2000  # deterministic budget
plan = cogdrive.Planner(options).plan(scene, t=40, predictor=model, target_speed=8.0)
print(f"plan at 4.0 s: {plan.status}, {len(plan.branches)} branches, "
      f"{'fallback ' + plan.fallback if plan.used_fallback else 'no fallback'}, "
      f"{plan.qp_iterations} QP iterations, {1e3 * plan.solve_time_s:.1f} ms")
for b in plan.branches:
    print(f"  branch for modes {b['modes']}: p={b['probability']:.2f}, ends at v={b['states'][-1, 3]:.1f} m/s")
cogdrive.render(scene, str(out / "plan.png"), plan=plan)
metrics = cogdrive.simulate(scene, predictor=model, target_speed=8.0, pictures=str(out))
print(f"closed loop 6 s: progress {metrics['progress_m']:.1f} m ({metrics['progress_ratio']:.2f}x logged), "
      f"at-fault collision {metrics['at_fault_collision']}, fallbacks {metrics['fallbacks']} of {metrics['cycles']} cycles")
print(f"pictures: {out / 'plan.png'}, {out / 'snapshots.png'}, {out / 'run.gif'}")
