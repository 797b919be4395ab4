"""MuJoCo's humanoid (``model/humanoid/humanoid.xml`` of google-deepmind/mujoco: a free base and
21 hinges, 27 degrees of freedom, 21 motors) planned through the ``--mjcf`` path as a user would,
the file unchanged.

The task: from the model's reference pose, in free fall (the plan is contact-free; the floor is
the twin's), reach in 1 s a crouch with the arms bent — both hips flexed to −0.6 rad, both knees
to −0.8 rad, both elbows to −1.0 rad — with the least effort, on 20 intervals; the end is not at
rest (a falling body cannot stop). Each configuration (dynamics form, transcription, interpreted
or compiled) runs to convergence, or to IPOPT's wall-time limit of ``TIME_LIMIT_S``, in a process
of its own from an empty build cache, and reports the wall time of the whole plan (building the
NLP, compiling it, solving), the iterations, and the peak memory of the process and of the
compiler. An NLP whose C is over 20 MB runs interpreted (``benchmarks/scaling.py``).

    python benchmarks/humanoid.py PATH/TO/mujoco/model/humanoid/humanoid.xml
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks.scaling import measure  # noqa: E402

GOAL = {"hip_y_right": -0.6, "hip_y_left": -0.6, "knee_right": -0.8, "knee_left": -0.8,
        "elbow_right": -1.0, "elbow_left": -1.0}
FORMS = (("radau", "rnea"), ("radau", "aba"), ("shooting", "aba"))
# chosen: four times the goal's 30 s, enough to tell a form that meets it from one that does not
TIME_LIMIT_S = 120.0


def task_toml(transcription: str) -> str:
    goal = ", ".join(f"{k} = {v!r}" for k, v in GOAL.items())
    method = ('method = "collocation"\nscheme = "radau"\ndegree = 3\n'
              if transcription == "radau" else 'method = "multiple_shooting"\n')
    return (f"[task]\ngoal = {{ {goal} }}\ngoal_at_rest = false\nhorizon = 1.0\n"
            f"[transcription]\nintervals = 20\n{method}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("model", type=Path)
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        spec = json.loads(args.child)
        print(json.dumps(measure(args.model, task_toml(spec["transcription"]), spec)))
        return
    rows = []
    for transcription, algorithm in FORMS:
        for compiled in (False, True):
            spec = {"transcription": transcription, "algorithm": algorithm,
                    "compiled": compiled, "max_iter": 1000, "time_limit": TIME_LIMIT_S}
            print(f"humanoid: {spec}", file=sys.stderr, flush=True)
            p = subprocess.run([sys.executable, __file__, str(args.model.resolve()), "--child",
                                json.dumps(spec)], capture_output=True, text=True, cwd=ROOT)
            rows.append(json.loads(p.stdout.strip().splitlines()[-1]) if p.returncode == 0
                        else {**spec, "status": "error",
                              "error": (p.stderr.strip().splitlines() or ["?"])[-1]})
    from planner.planning import versions

    print(json.dumps({"benchmark": "humanoid", "model": args.model.name, "goal": GOAL,
                      "horizon_s": 1.0, "intervals": 20, "runs": rows,
                      "goal_wall_s": 30.0, "goal_peak_mb": 2048.0,
                      "versions": versions()}, indent=2))


if __name__ == "__main__":
    main()
