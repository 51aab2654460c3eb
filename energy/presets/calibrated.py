"""Blade-section constants fitted to bench data, shared by the presets that use them.

The T-Motor 28" values come from ``energy.calibration.fit_bench`` on the pyBEMT project's
bench measurements (``energy/data/tmotor28/tmotor28_data.csv``, geometry ``tmotor28.ini``), rounded:

    droneroute calibrate energy/data/tmotor28/tmotor28_data.csv --drone examples/tmotor28_bench.json

gives α0 = −3.51°, c_d = 0.0216 with a = 5.7/rad, fitting thrust to 3.4 % and torque to
1.4 % RMS (α0 = 0 under-predicts thrust by 35 %). ``tests/test_calibration.py`` re-runs
the fit and checks these constants against it.
"""

TMOTOR28_ZERO_LIFT_DEG = -3.51
TMOTOR28_BLADE_DRAG = 0.0216
