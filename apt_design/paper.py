"""Every figure the source paper reports (Li et al., IEEE TII 2018; docs/paper.md), in one place.

The report, the paper check, the studies and the tests read them from here; nothing else in the
package copies a paper figure.
"""

from __future__ import annotations

__all__ = ["RIG_FS_HZ", "PAPER_PI_SIM", "PAPER_PI_PROTO", "PAPER_CASCADE_SIM", "PAPER_CASCADE_PROTO", "PAPER_FIGURES",
           "PAPER_FIGURES_PROTOTYPE", "TABLE2_PAPER", "TABLE3_PAPER", "PAPER_COUPLING_LOSS"]

RIG_FS_HZ = 10_000.0
"""The rig's sampling and control rate (docs/physics.md, the rig): the default rate of every command and function."""
PAPER_PI_SIM = (0.0052, 23.0)
"""The baseline KPI = kp + ki/s of the simulation (docs/physics.md, controllers)."""
PAPER_PI_PROTO = (0.0047, 20.8)
"""The baseline KPI of the prototype (docs/physics.md, controllers)."""

PAPER_CASCADE_SIM = {"current": (114.59, 114.59 * 4902), "velocity": (53.05, 53.05 * 452.49),
                     "position": (10.42, 10.42 * 1.68)}
"""The gimbal cascade of the simulation (docs/physics.md, controllers) as (kp, ki), u = kp e + ki ∫e (the paper writes Kp(1 + Ki/s))."""
PAPER_CASCADE_PROTO = {"current": (2.452, 824.01), "velocity": (0.132, 15.0), "position": (22.3, 1.316)}
"""The prototype's gimbal cascade (docs/physics.md, controllers) as (kp, ki)."""

PAPER_FIGURES = {"pi": {"gain_margin_db": 1.9, "phase_margin_deg": 52.0, "rise_time_s": 1.3e-3,
                        "scanning_rms_urad": 1.75, "pointing_rms_urad": 1.53},
                 "composite": {"gain_margin_db": 4.4, "phase_margin_deg": 50.0, "rise_time_s": 0.9e-3,
                               "scanning_rms_urad": 0.29, "pointing_rms_urad": 0.37}}
"""Paper, simulation (Sec. V)."""
PAPER_FIGURES_PROTOTYPE = {"pi": {"gain_margin_db": None, "phase_margin_deg": None, "rise_time_s": 4.6e-3,
                                  "scanning_rms_urad": None, "pointing_rms_urad": None},
                           "composite": {"gain_margin_db": None, "phase_margin_deg": None, "rise_time_s": 1.5e-3,
                                         "scanning_rms_urad": None, "pointing_rms_urad": None}}
"""Paper, prototype: only the square-wave rise times are given for the FSM alone (Table II is below)."""
TABLE2_PAPER = {"pi": {"sine 5 Hz": 6.68, "square 2 Hz": 17.69, "triangle 2 Hz": 2.40, "random 0-10 Hz": 6.62},
                "composite": {"sine 5 Hz": 1.70, "square 2 Hz": 11.87, "triangle 2 Hz": 0.52,
                              "random 0-10 Hz": 2.21}}
"""The paper's Table II: RMS error (µrad) of the prototype's FSM alone, measured."""
TABLE3_PAPER = {"scanning_1": 7.76, "pointing_1": 10.71, "scanning_2": 7.82}
"""The paper's Table III: the whole prototype system's LOS error RMS (µrad): scanning and pointing with one target,
scanning with two."""
PAPER_COUPLING_LOSS = TABLE3_PAPER["scanning_2"] / TABLE3_PAPER["scanning_1"] - 1.0
"""Two-target against one-target scanning error, Table III: +0.77 %."""
