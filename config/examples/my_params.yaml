# One flat set of primitive parameters (Table 1's 21; the default preset's 8-parameter extension
# is optional: absent = 0 = the paper's primitives). `primlafd episode --params FILE` runs it.
# A value outside its range, a missing or unknown name, or NaN is refused with one line naming it.
# These are config/expert_params.yaml's hand-found rj45 values.
contact_displacement: 0.03        # alignment ends 30 mm above the nominal plate (eq. 4-5)
contact_force_threshold: 3.0      # N: contact when f_z exceeds this (eq. 5's η)
search_amplitude_x: 0.007         # m: the Lissajous figure's half-widths (eq. 6's A, B)
search_amplitude_y: 0.007
search_frequency: 0.06            # 1/s
yaw_frequency: 0.6                # 1/s
search_depth: 0.016               # m: how far below the plate the search presses (γ)
search_exit_depth: 0.002          # m: the drop below entry that ends the search (ζ)
search_stiffness_x: 600.0         # N/m
search_stiffness_y: 600.0
search_stiffness_z: 400.0
search_stiffness_roll: 10.0       # N m/rad
search_stiffness_pitch: 10.0
search_stiffness_yaw: 3.0
insertion_depth: 0.04             # m (eq. 7's λ)
insertion_stiffness_x: 600.0
insertion_stiffness_y: 600.0
insertion_stiffness_z: 600.0
insertion_stiffness_roll: 0.5
insertion_stiffness_pitch: 0.5
insertion_stiffness_yaw: 0.5
