#!/usr/bin/env python3
"""Check a collector-hil FMU with fmpy (tests/it/fmu.rs runs this; docs/fmu.md).

  validate FMU                      fmpy's validation finds no problem
  compare FMU CSV SPEED DURATION    fmpy.simulate_fmu at SPEED m/s equals `simulate`'s CSV
                                    to the CSV's printed digits
  closed-loop FMU SPEED DURATION OUT
                                    a Python skyhook controller (the law of
                                    src/controller/skyhook.rs) closes the loop over the
                                    FMU's CAN outputs, tick by tick; passive then skyhook;
                                    the skyhook run's collector displacement per tick to OUT
"""
import csv
import sys

import fmpy
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

# The CSV's columns, the FMU output each is, and the format `simulate` prints it with.
COLUMNS = [
    ("position_m", "position", "%.6f"),
    ("speed_m_per_s", "speed_out", "%.6f"),
    ("span_index", "span_index", "%d"),
    ("span_phase", "span_phase", "%.6f"),
    ("collector_disp_m", "collector_disp", "%.9e"),
    ("collector_vel_m_per_s", "collector_vel", "%.9e"),
    ("collector_acc_m_per_s2", "collector_acc", "%.9e"),
    ("rail_upper_under_m", "rail_upper_under", "%.9e"),
    ("rail_lower_under_m", "rail_lower_under", "%.9e"),
    ("rail_upper_midspan_m", "rail_upper_midspan", "%.9e"),
    ("rail_lower_midspan_m", "rail_lower_midspan", "%.9e"),
    ("brush_upper_pressure_n", "brush_upper_pressure", "%.6f"),
    ("brush_lower_pressure_n", "brush_lower_pressure", "%.6f"),
    ("contact_lost_upper", "contact_lost_upper", "%d"),
    ("contact_lost_lower", "contact_lost_lower", "%d"),
    ("brush_upper_gap_m", "brush_upper_gap", "%.9e"),
    ("brush_lower_gap_m", "brush_lower_gap", "%.9e"),
]


def validate(path):
    problems = validate_fmu(path)
    for p in problems:
        print("problem:", p)
    print(f"fmpy {fmpy.__version__} validate: {len(problems)} problems")
    return 0 if not problems else 1


def step_of(md):
    return float(md.defaultExperiment.stepSize)


def compare(path, csv_path, speed, duration):
    md = read_model_description(path)
    dt = step_of(md)
    names = [c[1] for c in COLUMNS]
    r = simulate_fmu(path, start_values={"speed": speed}, stop_time=duration,
                     step_size=dt, output_interval=dt, output=names)
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    if len(rows) != len(r):
        print(f"rows: CSV {len(rows)}, FMU {len(r)}")
        return 1
    worst = 0
    for k, (row, out) in enumerate(zip(rows, r)):
        for col, name, fmt in COLUMNS:
            got = fmt % (int(out[name]) if fmt == "%d" else out[name])
            if float(got) != float(row[col]):
                worst += 1
                if worst <= 5:
                    print(f"row {k} {col}: CSV {row[col]}, FMU {got} ({out[name]!r})")
    print(f"compared {len(rows)} rows x {len(COLUMNS)} columns: {worst} differ")
    return 0 if worst == 0 else 1


class Skyhook:
    """DamperForce = -c * CollectorVel, clamped, from PlantMotion.CollectorVel (mm/s)."""

    def __init__(self, c, max_force):
        self.c, self.max_force = c, max_force

    def force(self, collector_vel_mm_s):
        vel = collector_vel_mm_s / 1000.0
        return min(max(-self.c * vel, -self.max_force), self.max_force)


def run_loop(path, md, unzipdir, speed, duration, controller):
    vr = {v.name: v.valueReference for v in md.modelVariables}
    dt = step_of(md)
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
    fmu.instantiate()
    fmu.setFloat64([vr["speed"]], [speed])
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    ticks = round(duration / dt)
    disp = []
    t = 0.0
    for k in range(ticks):
        if controller is not None:
            v = fmu.getFloat64([vr["PlantMotion.CollectorVel"]])[0]
            fmu.setInt32([vr["damper_mode"]], [1])
            fmu.setFloat64([vr["damper_force"]], [controller.force(v)])
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        t = (k + 1) * dt
        disp.append(fmu.getFloat64([vr["collector_disp"]])[0])
    fmu.terminate()
    fmu.freeInstance()
    return disp


def half_range(xs):
    return 0.5 * (max(xs) - min(xs))


def closed_loop(path, speed, duration, out):
    md = read_model_description(path)
    unzipdir = extract(path)
    params = {v.name: v.start for v in md.modelVariables if v.causality == "parameter"}
    max_force = float(params["hil.actuator.max_force"])
    passive = run_loop(path, md, unzipdir, speed, duration, None)
    active = run_loop(path, md, unzipdir, speed, duration, Skyhook(2000.0, max_force))
    last = len(passive) // 3
    a, b = half_range(passive[-last:]), half_range(active[-last:])
    print(f"collector half range over the last third: passive {a:.6e} m, skyhook {b:.6e} m, "
          f"ratio {b / a:.4f}")
    with open(out, "w") as f:
        f.write("passive,skyhook\n")
        for p, s in zip(passive, active):
            f.write(f"{p!r},{s!r}\n")
    return 0


def main(argv):
    cmd, *rest = argv
    if cmd == "validate":
        return validate(rest[0])
    if cmd == "compare":
        return compare(rest[0], rest[1], float(rest[2]), float(rest[3]))
    if cmd == "closed-loop":
        return closed_loop(rest[0], float(rest[1]), float(rest[2]), rest[3])
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
