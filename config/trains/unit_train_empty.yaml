# The same 20-wagon unit train returning empty: each wheel carries about a
# quarter of a loaded one's load (the wagon's tare less its running gear).
# A 100 mm flat on axle 1 of wagon 5.  Front to back.
# The file's format: wheelflat_ros/schema/consist.py (read_consist).
vehicles:
  - {type: wagon, count: 4, load: empty, axle_flat_lengths_mm: [0, 0, 0, 0]}
  - {type: wagon, load: empty, axle_flat_lengths_mm: [100, 0, 0, 0]}
  - {type: wagon, count: 15, load: empty, axle_flat_lengths_mm: [0, 0, 0, 0]}
