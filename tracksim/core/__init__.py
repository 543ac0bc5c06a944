"""The closed loop, independent of MuJoCo: courses, the ICR kinematic plant, navigation sensors, the loop itself,
trajectories and the paper's metrics. Imports only :mod:`tracksim_controllers` and itself."""
