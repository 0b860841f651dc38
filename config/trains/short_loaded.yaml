# A short loaded train: three four-axle gondola wagons, every wheel sound.
# Front to back.
# The file's format: wheelflat_ros/schema/consist.py (read_consist).
vehicles:
  - {type: wagon, count: 3, load: loaded, axle_flat_lengths_mm: [0, 0, 0, 0]}
