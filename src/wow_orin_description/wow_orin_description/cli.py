"""`wow-orin-model`: write the MJCF/URDF of a design, or print its summary."""

from __future__ import annotations

import argparse
import json
import sys

from wow_orin_description.mjcf import ModelOptions, build_mjcf
from wow_orin_description.robot import DesignError, check_design, load_robot
from wow_orin_description.urdf import build_urdf


def main(argv: list[str] | None = None) -> int:
    spec = load_robot()
    p = argparse.ArgumentParser(prog="wow-orin-model", description=__doc__)
    p.add_argument("--thigh", default=str(spec.nominal_thigh), help="thigh length, m")
    p.add_argument("--shin", default=str(spec.nominal_shin), help="shin length, m")
    p.add_argument("--format", choices=("mjcf", "urdf"), default="mjcf")
    p.add_argument("--coupling", choices=("parallel", "mirror"), default="parallel")
    p.add_argument("-o", "--output", help="write the model here instead of stdout")
    p.add_argument("--summary", action="store_true", help="print the design's summary")
    p.add_argument("--json", action="store_true", help="summary as one JSON object")
    args = p.parse_args(argv)
    try:
        thigh, shin = check_design(args.thigh, args.shin, spec.design_space)
    except DesignError as e:
        print(f"wow-orin-model: error: {e}", file=sys.stderr)
        return 2
    if args.summary:
        from wow_orin_description.summary import design_summary

        s = design_summary(thigh, shin, ModelOptions(coupling=args.coupling))
        if args.json:
            print(json.dumps(s))
        else:
            print(f"Wow Orin, thigh {thigh:.2f} m, shin {shin:.2f} m: "
                  f"{s['total_mass_kg']:.2f} kg, standing height {s['standing_height_m']:.3f} m, "
                  f"one leg {s['leg_mass_kg']:.2f} kg, {s['n_actuators']} actuators, "
                  f"{s['n_hinge_joints']} hinges (roll coupled: {args.coupling})")
        return 0
    if args.format == "mjcf":
        text = build_mjcf(thigh, shin, ModelOptions(coupling=args.coupling))
    else:
        text = build_urdf(thigh, shin, args.coupling)
    if args.output:
        with open(args.output, "w") as f:
            f.write(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
