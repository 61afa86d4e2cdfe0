# A search space for `primlafd train --space FILE`: name: [low, high], each inside its Table-1
# range. Parameters not listed keep their Table-1 range; a zero-width one is widened to 1 % of it.
search_amplitude_x: [0.004, 0.010]
search_amplitude_y: [0.004, 0.010]
search_exit_depth: [0.001, 0.004]
insertion_stiffness_roll: [0.0, 2.0]
insertion_stiffness_pitch: [0.0, 2.0]
