"""The physics of a turntable alignment, in the order the data flows.

* :mod:`.frames`: frames, rotations and the attitude-error convention.
* :mod:`.earth`: WGS-84 earth rate, gravity, radii and the alignment site.
* :mod:`.scheme`: turntable schemes (segments, presets) and their smooth profiles.
* :mod:`.sway`: a base that sways (sinusoidal Euler angles, lever arm) and its closed-form motion.
* :mod:`.signals`: ideal IMU signals of a turntable-mounted IMU on a still or swaying body.
* :mod:`.sensor_errors`: the IMU error model: spec, per-run draws, corruption.
* :mod:`.strapdown`: the nonlinear strapdown INS.
* :mod:`.motion`: truth simulation (signals -> errors -> strapdown) and free inertial runs.
"""
