"""Hypothesis strategies for drones inside a realistic envelope, shared by the energy tests."""

from __future__ import annotations

from hypothesis import reject
from hypothesis import strategies as st

from energy import Drone, InfeasibleError, solve_optimum
from energy.presets.blades import dji9450_stations, tmotor28_stations

INCH_M = 0.0254


@st.composite
def realistic_drones(draw: st.DrawFn) -> Drone:
    """Quad-, hexa- and octocopters of 1-25 kg with 10-30 inch cambered propellers.

    The optimum is left free (max_pitch 80°, no rotor-speed limit) so that the scaling
    laws are tested, not the limits.
    """
    rotors = draw(st.sampled_from([4, 6, 8]))
    diameter_in = draw(st.floats(10, 30))
    radius = diameter_in * INCH_M / 2
    shape = draw(st.sampled_from([tmotor28_stations, dji9450_stations]))
    hub, stations = shape(radius)
    # Disc loading between light camera drones and heavy lifters: 60-250 N/m² at hover.
    area = rotors * 3.14159 * radius**2
    loading = draw(st.floats(60, 250))
    mass = loading * area / 9.80665
    drone = Drone(
        name="hypothesis drone",
        empty_mass_kg=mass,
        max_payload_kg=mass,
        rotor_count=rotors,
        blades_per_rotor=draw(st.sampled_from([2, 3])),
        rotor_radius_m=radius,
        root_cutout_m=hub,
        blade_stations=stations,
        lift_slope_per_rad=draw(st.floats(5.0, 6.2)),
        zero_lift_angle_deg=draw(st.floats(-5.0, 0.0)),
        blade_drag_coefficient=draw(st.floats(0.01, 0.03)),
        # C_BD grows with frontal area, ~ m^(2/3); the presets span 0.012-0.03 kg^(1/3)/m.
        body_drag_coefficient_kg_per_m=draw(st.floats(0.01, 0.06)) * mass ** (2 / 3),
        battery_energy_wh=draw(st.floats(50, 2000)),
        max_pitch_deg=80.0,
    )
    # A few draws (a big rotor with little body drag) put the energy minimum in the windmill
    # state, which the model does not cover and solve_optimum refuses by name; they are
    # outside the envelope these laws are claimed for, so they are drawn again.
    try:
        solve_optimum(drone)
    except InfeasibleError:
        reject()
    return drone
