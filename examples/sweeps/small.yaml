# A small sweep (16 runs, about 20 s on 2 cores): two controllers on exp1 and exp3,
# the azimuth noise of the mark readings at two values, two seeds each.
#   formation sweep examples/sweeps/small.yaml --out out/sweep_small
scenarios: [exp1, exp3]
controllers: [refined, dwa]
grid:
  sensor.sigma_azimuth_deg: [1.0, 4.0]
seeds: [1, 2]
duration_s: 20
