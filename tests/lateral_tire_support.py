"""Synthetic steady-state axle samples for the lateral-tire fits (``TireData``)."""

from __future__ import annotations

import math

import numpy as np

from frictionlab.identification.tire import TireData
from frictionlab.models.parameters import VehicleParameters

WHEELS = ("fl", "fr", "rl", "rr")


def axle_samples(veh: VehicleParameters, seed: int = 5, alpha_max_deg: float = 7.0,
                 mu_ref: float = 1.0, with_moment: bool = False) -> TireData:
    """Samples of 16 steady-state segments (8 levels up to ``alpha_max_deg`` front slip,
    both directions, rear slip 0.9 of the front), static loads, pure slip, ``mu_ref``;
    the forces (and with ``with_moment`` the ``tau_a_ref`` moment) are zero, filled by the
    caller."""
    rng = np.random.default_rng(seed)
    levels = np.linspace(0.1, 1.0, 8) * math.radians(alpha_max_deg)
    a_f = np.concatenate([np.full(15, a) + rng.normal(0.0, 2e-4, 15) for a in levels])
    a_f = np.concatenate([a_f, -a_f])
    n = a_f.size
    z = np.zeros(n)
    return TireData(alpha={"fl": a_f, "fr": a_f, "rl": 0.9 * a_f, "rr": 0.9 * a_f},
                    Fz={"fl": z + veh.Fz_front, "fr": z + veh.Fz_front,
                        "rl": z + veh.Fz_rear, "rr": z + veh.Fz_rear},
                    kappa={w: z for w in WHEELS}, delta=z + 0.02, Ff=z, Fr=z,
                    tau=z if with_moment else None,
                    tau_source="tau_a_ref" if with_moment else "none", mu_ref=z + mu_ref,
                    seg_id=np.repeat(np.arange(16), 15), n_segments=16, combined=False,
                    slip_cov={w: np.zeros((3, n)) for w in WHEELS}, slip_noise={})


def vehicle_yaml(tmp_path, extra: str) -> str:
    """The packaged ``jaguar_s_type`` file with a ``lateral_tire`` block (50 / 52 kN/rad,
    C 1.65, E 0) and ``extra`` lines of that block appended, written into ``tmp_path``."""
    from frictionlab.config import resolve_config

    text = resolve_config("jaguar_s_type", "vehicles").read_text()
    path = tmp_path / "v.yaml"
    path.write_text(text + "lateral_tire:\n  family: similarity\n  C_alpha_front: 50000.0\n"
                    "  C_alpha_rear: 52000.0\n  shape_C: 1.65\n  curvature_E: 0.0\n" + extra)
    return str(path)
