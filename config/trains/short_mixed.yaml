# A short mixed train: four four-axle gondola wagons, loaded and empty in
# turn, one flatted wheel (an 80 mm flat on axle 3 of the second, empty,
# wagon, its centre on the rail at the start: angle 0).  Front to back.
# The file's format: wheelflat_ros/schema/consist.py (read_consist).
vehicles:
  - {type: wagon, load: loaded, axle_flat_lengths_mm: [0, 0, 0, 0]}
  - {type: wagon, load: empty, axle_flat_lengths_mm: [0, 0, 80, 0],
     axle_flat_angles_deg: [0, 0, 0, 0]}
  - {type: wagon, load: loaded, axle_flat_lengths_mm: [0, 0, 0, 0]}
  - {type: wagon, load: empty, axle_flat_lengths_mm: [0, 0, 0, 0]}
