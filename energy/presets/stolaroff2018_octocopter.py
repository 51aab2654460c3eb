"""Heavy delivery octocopter of the kind studied by Stolaroff et al. (2018), 16-inch props.

This is the preset the contract's examples call ``octo-16``. The paper by Patnaik, Michel
& Lin simulates an octorotor but does not publish its parameters, so this preset does not
claim to be that vehicle: it is a delivery octocopter in the class Stolaroff et al. model.

Sources
-------
- Body drag coefficient 0.21 kg/m and an 8 kg package class: J. K. Stolaroff et al.,
  "Energy use and life cycle greenhouse gas emissions of drones for commercial package
  delivery", Nature Communications 9, 409 (2018), octocopter case (½ρ C_D A with their
  frontal area and drag coefficient).

Assumptions
-----------
- Empty mass 10 kg including battery, battery 1,000 Wh: ASSUMPTIONS in the range of
  Stolaroff et al.'s octocopter (their battery mass fraction and specific energy).
- Propellers 16 inches, 2 blades (R = 0.2032 m), geometry the T-Motor 28" (pyBEMT)
  scaled down, with its bench calibration (``energy/calibration.py``): ASSUMPTION.
- Motor speed limit 900 rad/s: ASSUMPTION.
- Maximum take-off mass 18 kg (empty + the 8 kg package class): no manufacturer, so the
  rating is the design point. ASSUMPTION. Pitch limit 45°, climb 5 m/s, descent 3 m/s,
  min_thrust_to_weight 1.6, max_cruise_rotor_speed_fraction 0.85: the contract's
  defaults. ASSUMPTION.
- Drivetrain efficiency η = 0.80 (motor and speed controller only: Stolaroff et al.'s η
  also covers the propeller, which here is the rotor model's): the value fitted to the M100
  flights (``rodrigues2021_m100``), in the range of brushless-motor (80-90 %) times ESC
  (95-98 %) efficiencies. ASSUMPTION for this drone.
- Avionics power 50 W: autopilot, GNSS, a cellular or satellite link and the parcel
  release. ASSUMPTION; the form (a constant electrical term beside η) is Stolaroff et
  al.'s, the value is not theirs.
"""

from energy.drone import Drone
from energy.presets.blades import tmotor28_stations
from energy.presets.calibrated import TMOTOR28_BLADE_DRAG, TMOTOR28_ZERO_LIFT_DEG

ID = "octo-16"
_RADIUS_M = 16 * 0.0254 / 2
_HUB_M, _STATIONS = tmotor28_stations(_RADIUS_M)

DRONE = Drone(
    name="Delivery octocopter, 16-inch props (Stolaroff et al. 2018 class)",
    empty_mass_kg=10.0,
    max_payload_kg=8.0,
    max_takeoff_mass_kg=18.0,
    rotor_count=8,
    blades_per_rotor=2,
    rotor_radius_m=_RADIUS_M,
    root_cutout_m=_HUB_M,
    blade_stations=_STATIONS,
    zero_lift_angle_deg=TMOTOR28_ZERO_LIFT_DEG,
    blade_drag_coefficient=TMOTOR28_BLADE_DRAG,
    body_drag_coefficient_kg_per_m=0.21,
    drivetrain_efficiency=0.80,
    avionics_power_w=50.0,
    battery_energy_wh=1000.0,
    max_rotor_speed_radps=900.0,
)
