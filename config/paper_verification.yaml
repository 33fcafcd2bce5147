# The paper's verification case (Yang & Cao, Sect. 22.3.1, Figs. 22.2-22.3): no damping
# in bridge or vehicle, smooth road, Δt = 0.001 s, 40 elements.
# Units are SI throughout; signs and axes: docs/conventions.md.
# Write doubles with a decimal point (5.0, not 5): ROS 2 refuses an integer for a double.
bridge_sim:
  ros__parameters:
    bridge:
      length: 30.0                  # span L, m
      elastic_modulus: 27.5e9       # Young's modulus E, Pa
      second_moment_of_area: 0.175  # second moment of area I, m^4
      mass_per_length: 1000.0       # mass per unit length m̄, kg/m
      elements: 40                  # Hermitian cubic beam elements
      damping_ratio: 0.0            # no bridge damping
    vehicle:
      model: wheel_two_mass         # the paper's model
      sprung_mass: 1500.0           # m_v, kg
      unsprung_mass: 150.0          # m_u, kg
      suspension_stiffness: 170000.0  # k_v, N/m
      damping_ratio: 0.0            # no vehicle damping
      wheel_radius: 0.3             # R, m
      speed: 5.0                    # v, m/s
      start_position: 0.0           # wheel centre over the left support at t = 0, m
      contact_moment: true          # M_c = f_c Δx (zero on a smooth road anyway)
    road:
      profile: smooth               # no roughness
    solver:
      time_step: 0.001              # Δt, s (the paper's)
      substeps: 1                   # one Newmark step per sample, as the paper
    simulation:
      duration: 0.0                 # until the wheel centre leaves the bridge
    gravity: 9.81                   # m/s^2
