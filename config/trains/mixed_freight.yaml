# A short mixed freight train: five four-axle gondola wagons, two of them empty,
# one flatted wheel (an 80 mm flat on axle 2 of the third wagon).  Front to back.
# The file's format: wheelflat_ros/schema/consist.py (read_consist).
vehicles:
  - {type: wagon, load: loaded, axle_flat_lengths_mm: [0, 0, 0, 0]}
  - {type: wagon, load: empty, axle_flat_lengths_mm: [0, 0, 0, 0]}
  - {type: wagon, load: loaded, axle_flat_lengths_mm: [0, 80, 0, 0],
     axle_flat_angles_deg: [0, 0, 0, 0]}
  - {type: wagon, load: empty, axle_flat_lengths_mm: [0, 0, 0, 0]}
  - {type: wagon, load: loaded, axle_flat_lengths_mm: [0, 0, 0, 0]}
