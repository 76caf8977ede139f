"""The Simulink bridge: our parameters as Aerospace Blockset's block, and back.

The one-to-one mapping is the ``simulink`` field of the variable table; the block's library
path is ``SIMULINK_BLOCK`` (with its embedded newline). What is added here are the mask
settings the mapping depends on, which export always writes and import insists on.
"""
from __future__ import annotations

from generators.model.variables import PARAMETERS

# (our parameter, its Simulink mask parameter), in table order
MAPPED = [(p, p.simulink) for p in PARAMETERS if p.simulink]
UNMAPPED = [p for p in PARAMETERS if not p.simulink]

# Mask settings that select the equations and the ports we implement: each of them changes
# the block's ports, and ptype 'Earth (WGS84)' would discard a written R, F or w_E.
PINNED = {
    "mtype": ("Simple Variable", "the mass model with a fuel tank between mass_e and mass_f"),
    "ptype": ("Custom", "the planet is R, F and w_E as written (WGS84 would discard them)"),
    "angle_in": ("Internal", "the Greenwich angle starts at LPM0 and turns at w_E"),
    "vre_flag": ("off", "no relative-velocity (dm/dt V_re) input port"),
    "abi_flag": ("off", "no additional inertial-acceleration output port"),
}

# What ptype 'Earth (WGS84)' takes over: the table's defaults are the WGS84 planet in metres.
WGS84_PLANET = ("equatorial_radius", "flattening", "planet_rotation_rate")
FOOT = 0.3048  # metres, exactly: the English units state a WGS84 radius in feet

CAVEATS = """\
- The Simulink block is continuous: it has no SampleTime. Our sample_time and substeps (the
  RK4 substeps of one sample) have no counterpart and do not cross in either direction; in
  Simulink a fixed-step ode4 solver at T/substeps reproduces our integration.
- Export pins five mask settings, and import accepts only these: mtype 'Simple Variable' (the
  fuel-tank mass model), ptype 'Custom' (a block left on 'Earth (WGS84)' silently discards a
  written radius, flattening or rotation rate), angle_in 'Internal' (Greenwich starts at LPM0),
  vre_flag 'off' and abi_flag 'off' (each of these changes the block's ports).
- units is only a label on both sides: nothing is converted. The knots system
  'English (Velocity in kts)' is not offered.
"""
