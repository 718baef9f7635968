"""Table 1 of the 1972 report (hil-config/tacrv-1972.toml), in SI, and the default sweep
grid: the one parameter set both Python peers of `collector-hil sweep` share.

Report fidelity, first rail mode (eqs 19-21): dual-facing brushes (no net preload on the
rails), no collector weight on the rails (alpha = 0), undamped brushes, rail sag 4g/pi as
the excitation, rail modes reset to the static sag at each span entry.
"""
import math

IN, LBF, MPH, G = 0.0254, 4.4482216152605, 0.44704, 9.80665

MC = 0.259 * LBF / IN  # collector mass, kg
K = 200 * LBF / IN  # brush spring rate K1 = K2, N/m
C = 0.0  # brush damping C1 = C2 (damping ratio 0), N s/m
RHO_A = 0.0053 * LBF / IN**2  # rail mass per length, kg/m
SPAN = 150 * IN  # support spacing, m
W1 = 100.0  # first rail mode, rad/s
XI = 0.02  # rail damping ratio

W1SQ = W1 * W1
D1 = 2 * XI * W1
GAIN = 2 / (RHO_A * SPAN)
GRAV = 4 * G / math.pi
WAVE = math.pi / SPAN
SAG = GRAV / W1SQ  # first-mode static sag: the rails' state at every span entry

# The default grid of `collector-hil sweep` (the [sweep] table of tacrv-1972.toml).
SPEEDS_MPH = [5.0 + 0.5 * k for k in range(591)]
DURATION, STEP, WINDOW = 10.0, 1e-4, 2.0


def sweep_steps(duration, step, window):
    """Steps of a run and the first step inside the final window (as crates/kernels/src/window.rs)."""
    steps = _round(duration / step)
    return steps, max(steps - _round(window / step), 0)


def _round(x):
    """Half away from zero, as Rust's f64::round (Python's round() goes to even)."""
    return int(math.floor(x + 0.5))


MAX_STEPS = 10_000_000


def check_grid(duration, step, window):
    """A message naming the flag if the run's grid is not one to run, else None."""
    for name, x in (("duration", duration), ("step", step), ("window", window)):
        if not (math.isfinite(x) and x > 0):
            return f"--{name} {x}: must be a positive number of seconds"
    if duration / step > MAX_STEPS:
        return f"--duration {duration} / --step {step}: more than {MAX_STEPS} steps per speed"
    return None
