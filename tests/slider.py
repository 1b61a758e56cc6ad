"""A 1-D force-tracking experiment on urdf/slider1dof.urdf, as a raw config dict."""

from __future__ import annotations

from pathlib import Path

URDF = Path(__file__).parents[1] / "urdf" / "slider1dof.urdf"


def slider_raw(kind, fd=10.0, ke=25000.0, xe=0.005, ke_est=30000.0, xe_est=0.006,
               options=None, duration=0.5, sensor=None):
    """Slider approaching a surface at x_e (profile or number) from x = 0 at 0.1 m/s."""
    ctrl = {"kind": kind, "K": 100.0}  # Lambda = 0.1 kg: K / Lambda = 1000 1/s
    if options:
        ctrl[kind] = dict(options)
    raw = {
        "name": f"slider_{kind}",
        "simulation": {"duration": duration, "dt": 1e-4},
        "robot": {"urdf": str(URDF), "gravity": [0.0, 0.0, 0.0], "q0": [0.0]},
        "task": {"frame": "tip", "axes": ["x"],
                 "free_space": {"m_d": 1.0, "b_d": 2000.0, "k_d": 1.0e6, "k_f": 1.0}},
        "axes": {"x": {
            "control": "force",
            "desired_position": {"type": "linear", "slope": 0.1, "offset": 0.0},
            "desired_force": fd,
            "contact": {"b_d": 100.0, "k_d": 8000.0, "k_f": 4.0, "xe_estimate": xe_est,
                        "ke_estimate": ke_est},
            "environment": {"position": xe, "stiffness": ke},
        }},
        "contact": {"detection": "threshold", "threshold": 0.5, "blend_time": 0.005},
        "controller": ctrl,
        "metrics": {"window_start": min(0.3, duration / 2)},
    }
    if sensor:
        raw["sensor"] = dict(sensor)
    return raw
