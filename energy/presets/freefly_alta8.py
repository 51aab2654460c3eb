"""Freefly Alta 8-like octocopter.

Sources
-------
- Airframe 6.2 kg without batteries, payload capacity 9.1 kg, maximum take-off mass
  18.1 kg, 8 rotors, 18x6-inch 2-blade propellers (R = 0.2286 m): Freefly Systems, Alta 8
  specifications.
- Empty mass 9.0 kg *with* batteries: the same specification's MTOW less its payload
  capacity (18.1 − 9.1 kg), which leaves 2.8 kg of batteries on the 6.2 kg airframe (the
  previous 6.2 kg left the batteries out). Empty + payload = 18.1 kg = MTOW.

Assumptions
-----------
- Battery: two 6S 10 Ah packs (2 × 22.2 V × 10 Ah = 444 Wh), a common Alta 8 setup; about
  1.4 kg each, consistent with the 2.8 kg above. ASSUMPTION.
- Body drag coefficient C_BD = ½ρ C_D A = 0.5 × 1.225 × 1.0 × 0.20 = 0.1225 kg/m, a stated
  frontal-area estimate, not a measurement. ASSUMPTION: frontal area A ≈ 0.20 m² (centre
  hub and battery trays about 0.35 × 0.20 m = 0.07 m²; eight motor pods and arms seen
  nearly edge-on about 0.06 m²; landing gear and gimbal mount about 0.07 m²) and C_D ≈ 1.0
  for such a bluff assembly. (The M100's fitted 0.0889 kg/m is ½ρ C_D A with C_D·A ≈
  0.145 m²; the Alta 8's larger frame and the 0.21 kg/m of Stolaroff et al.'s heavier
  octocopter bracket the estimate.) The previous 0.10 kg/m had no source.
- Drivetrain efficiency η = 0.80 (motor and speed controller; the propeller is in the
  rotor model), in the range of brushless-motor (80-90 %) times ESC (95-98 %) efficiencies
  at part load. ASSUMPTION: not measured on an Alta 8.
- Avionics power 30 W: flight controller, GNSS, radio link and a camera gimbal's
  electronics. ASSUMPTION (the same constant term Stolaroff et al. 2018 carry beside η;
  the value is not theirs).
- Blade geometry: the T-Motor 28" propeller (pyBEMT) scaled to 18 inches, with its bench
  calibration (zero-lift angle and profile drag, ``energy/calibration.py``).
- Motor speed limit 700 rad/s: ASSUMPTION typical of 18-inch heavy-lift motors on 6S.
- Pitch limit 35°, climb 5 m/s, descent 3 m/s: ASSUMPTIONS (Freefly publishes none; the
  M100's published 35° tilt and typical heavy-lift vertical limits).
- min_thrust_to_weight 1.6 and max_cruise_rotor_speed_fraction 0.85: the contract's
  defaults. ASSUMPTION.
"""

from energy.drone import Drone
from energy.presets.blades import tmotor28_stations
from energy.presets.calibrated import TMOTOR28_BLADE_DRAG, TMOTOR28_ZERO_LIFT_DEG

ID = "alta8"
_RADIUS_M = 18 * 0.0254 / 2
_HUB_M, _STATIONS = tmotor28_stations(_RADIUS_M)
_FRONTAL_AREA_M2 = 0.20  # ASSUMPTION, see above
_DRAG_COEFFICIENT = 1.0  # ASSUMPTION, see above

DRONE = Drone(
    name="Freefly Alta 8-like octocopter",
    empty_mass_kg=9.0,
    max_payload_kg=9.1,
    max_takeoff_mass_kg=18.1,
    rotor_count=8,
    blades_per_rotor=2,
    rotor_radius_m=_RADIUS_M,
    root_cutout_m=_HUB_M,
    blade_stations=_STATIONS,
    zero_lift_angle_deg=TMOTOR28_ZERO_LIFT_DEG,
    blade_drag_coefficient=TMOTOR28_BLADE_DRAG,
    body_drag_coefficient_kg_per_m=round(0.5 * 1.225 * _DRAG_COEFFICIENT * _FRONTAL_AREA_M2, 4),
    drivetrain_efficiency=0.80,
    avionics_power_w=30.0,
    battery_energy_wh=444.0,
    max_rotor_speed_radps=700.0,
    max_pitch_deg=35.0,
    max_climb_rate_mps=5.0,
    max_descent_rate_mps=3.0,
)
