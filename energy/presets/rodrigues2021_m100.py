"""DJI Matrice 100-like quadcopter, as flown in the Rodrigues et al. (2021) delivery data set.

Sources
-------
- Empty mass 2.431 kg (with the TB48D battery), maximum take-off mass 3.6 kg, maximum tilt
  angle 35°, maximum ascent speed 5 m/s and maximum descent speed 4 m/s: DJI Matrice 100
  specifications (dji.com/matrice100/info). The payload limit below keeps empty + payload
  = 3.431 kg within that MTOW.
- The flights the drag and power terms are fitted to: T. A. Rodrigues et al.,
  "In-flight positional and energy use data set of a DJI Matrice 100 quadcopter for small
  package delivery", Scientific Data 8, 155 (2021): that M100 weighed 3.715 kg with its
  battery and sensor package (above DJI's empty mass) and carried 0-500 g.
- 4 rotors with 2-blade 13-inch DJI 1345 propellers, 13 in diameter and 4.5 in nominal
  pitch (R = 0.1651 m, P/D = 0.35), and the TB48D battery, 129.96 Wh (22.8 V, 5700 mAh):
  DJI Matrice 100 specifications.
- Body drag coefficient 0.0889 kg/m: fitted here, from the attitude force balance
  C_BD·V_a² = m g tan θ on the eight cruise flights of that data set, with the body-frame
  twist velocities rotated by the attitude quaternion and a steady wind per flight
  (``validation/attitude.py``; ``droneroute validate`` reports it as
  ``flights.attitude.body_drag_coefficient_kg_per_m`` and ``tests/test_validation.py``
  re-runs the fit and checks this value). It uses no power data. It is uncertain: left-
  one-flight-out it ranges 0.082-0.094 kg/m, and a fitted attitude-sensor offset moves it
  to 0.110 (``flights.body_drag_interval``); it is also well above the ~0.035 kg/m the
  stock M100's 22 m/s top speed would imply, so speeds above about 12 m/s are untested.
  (The earlier 0.0275 kg/m was attributed to Liu et al., ICUAS 2017, who flew a 3DR
  IRIS+, not an M100.)
- Drivetrain efficiency η = 0.825 and avionics power 79.3 W: the two level terms of
  P_elec = P_shaft/η + P_avionics fitted, by duration-weighted least squares, to the
  measured electrical power of the same flights at the attitude-derived airspeed
  (``validation/flights.py``, ``flights.power_fit``; the same test checks them). η is
  motor and speed controller only, in the range of brushless-motor (80-90 %) times ESC
  (95-98 %) efficiencies; the avionics term also carries the data set's sensor and
  computer payload and whatever constant power the rotor model misses, so it is a
  fitted constant, not a measured draw. Leave-one-flight-out, the fit predicts a
  flight's power to the ``flights.held_out_rms_relative_error`` of the validation. The two
  are not separately identifiable (across folds η ranges widely and is strongly correlated
  with the avionics term, ``flights.efficiency_across_folds``): only their combination is
  measured, and for a stock M100 without the data set's sensor computer the avionics term
  is an ASSUMPTION (an upper estimate).
- Motor speed limit 800 rad/s: DJI 3510H motor, 350 rpm/V at 22.8 V gives about 836 rad/s
  unloaded. ASSUMPTION: 800 rad/s usable under load.

Assumptions
-----------
- Blade geometry: the 1345's blade is not published. The chord (c/R) and the radial shape
  of the twist are the measured T-Motor 28" propeller's (pyBEMT), scaled to 13 inches; the
  twist is shifted by +0.56° so that the blade angle at 0.75R gives the 1345's nominal
  4.5 in pitch (``energy.presets.blades.pitched_stations``). ASSUMPTION: a geometrically
  similar planform. Its hover figure of merit is about 0.71, inside the 0.63-0.72 measured
  for the T-Motor 28" (the DJI 9450 geometry used before gave an implausible 0.79).
- zero_lift_angle_deg and blade_drag_coefficient: the values fitted to the T-Motor 28"
  bench data (``energy/presets/calibrated.py``), the propeller whose blade shape is used.
- max_payload_kg 1.0: DJI rates the M100 by its MTOW, not a payload; 1.0 kg is within
  MTOW − empty mass (1.169 kg) with 169 g to spare for mounts. ASSUMPTION.
- min_thrust_to_weight 1.6 and max_cruise_rotor_speed_fraction 0.85: the contract's
  defaults (a thrust-to-weight of 1.5-2 at MTOW is the usual multirotor headroom).
  ASSUMPTION.
- Battery reserve 20 % and lift slope 5.7/rad: the contract's defaults.
"""

from energy.drone import Drone
from energy.presets.blades import pitched_stations
from energy.presets.calibrated import TMOTOR28_BLADE_DRAG, TMOTOR28_ZERO_LIFT_DEG

ID = "m100"
_RADIUS_M = 13 * 0.0254 / 2
_PITCH_M = 4.5 * 0.0254
_HUB_M, _STATIONS = pitched_stations(_RADIUS_M, _PITCH_M)

# Fitted by validation/ (see the module docstring); tests/test_validation.py re-fits them.
BODY_DRAG_COEFFICIENT_KG_PER_M = 0.0889
DRIVETRAIN_EFFICIENCY = 0.825
AVIONICS_POWER_W = 79.3

DRONE = Drone(
    name="DJI Matrice 100-like quadcopter (Rodrigues et al. 2021)",
    empty_mass_kg=2.431,
    max_payload_kg=1.0,
    max_takeoff_mass_kg=3.6,
    rotor_count=4,
    blades_per_rotor=2,
    rotor_radius_m=_RADIUS_M,
    root_cutout_m=_HUB_M,
    blade_stations=_STATIONS,
    zero_lift_angle_deg=TMOTOR28_ZERO_LIFT_DEG,
    blade_drag_coefficient=TMOTOR28_BLADE_DRAG,
    body_drag_coefficient_kg_per_m=BODY_DRAG_COEFFICIENT_KG_PER_M,
    drivetrain_efficiency=DRIVETRAIN_EFFICIENCY,
    avionics_power_w=AVIONICS_POWER_W,
    battery_energy_wh=129.96,
    max_rotor_speed_radps=800.0,
    max_pitch_deg=35.0,
    max_climb_rate_mps=5.0,
    max_descent_rate_mps=4.0,
)
