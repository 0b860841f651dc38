# A day at the measuring site: four short freight trains of 3-5 wagons, one
# after another, 60-120 s apart, at 60-100 km/h; then the same four again
# from the first, for ever (each round draws its random parts anew).
# The train files are relative to this file's folder.
# The file's format: wheelflat_ros/schema/timetable.py (read_timetable).
seed: 7
trains:
  # three loaded wagons, sound; the speed 75-85 km/h, drawn each round
  - {consist: ../trains/short_loaded.yaml, speed_kmh: 80, speed_jitter_kmh: 5,
     headway_s: 90}
  # four wagons, loaded and empty, one 80 mm flat; its angle the file's
  - {consist: ../trains/short_mixed.yaml, speed_kmh: 60, headway_s: 120,
     flat_angles: file}
  # five wagons, one 80 mm flat; now and then a fresh 30-80 mm flat on a wheel
  - consist: ../trains/mixed_freight.yaml
    speed_kmh: 100
    headway_s: 60
    random_flats: {probability: 0.01, length_mm: [30, 80]}
  # the three loaded wagons again, slower, before the day starts over
  - {consist: ../trains/short_loaded.yaml, speed_kmh: 70, headway_s: 120}
