# A 20-wagon loaded unit train: one type, one load, sound wheels but one
# 60 mm rounded (worn) flat on axle 3 of wagon 12.  Front to back.
# The file's format: wheelflat_ros/schema/consist.py (read_consist).
vehicles:
  - {type: wagon, count: 11, load: loaded, axle_flat_lengths_mm: [0, 0, 0, 0]}
  - {type: wagon, load: loaded, axle_flat_lengths_mm: [0, 0, 60, 0],
     flat_shape: [chord, chord, rounded, chord]}
  - {type: wagon, count: 8, load: loaded, axle_flat_lengths_mm: [0, 0, 0, 0]}
