# A fuller sweep (4 scenarios x 4 controllers x 4 grid points x 5 seeds = 320 runs):
# the paper's method against the refined controller, the feedback-linearising and
# dynamic-window baselines, with more sensor noise and lossier messages, keeping each
# run's overview plot. About 12 min of CPU (formation's estimate for the simulations,
# 3.6 min, plus about 1.5 s per run for its plot on the 2-core AMD EPYC), so about 6 min
# on two idle cores.
#   formation sweep examples/sweeps/full.yaml --out out/sweep_full
scenarios: [exp1, exp2, exp3, turns]
controllers: [paper, refined, desai, "dwa:heading_ref=leader"]
grid:
  sensor.sigma_distance_rel: [0.01, 0.03]
  comms.loss_prob: [0.01, 0.2]
seeds: {count: 5, start: 1}
duration_s: 40
outputs:
  plots: true        # DIR/runs/<id>.png: each run's overview.png
  timeseries: false  # DIR/runs/<id>.csv: each run's timeseries.csv
