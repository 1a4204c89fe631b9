name: stop_and_go
description: Leader drives and stops (8 s at 0.3 m/s, 4 s stopped, twice, then 8 s) with a column of three behind it.
duration_s: 36
leader:
  id: 1
  path:
    - {type: line, speed_m_s: 0.3, duration_s: 8}
    - {type: stop, duration_s: 4}
    - {type: line, speed_m_s: 0.3, duration_s: 8}
    - {type: stop, duration_s: 4}
    - {type: line, speed_m_s: 0.3, duration_s: 8}
formation: {shape: column, ids: [1, 2, 3], spacing_m: 0.9}
initial:
  in_formation: {offset_m: 0.15}
avoidance: {enabled: true}   # chains and stops: without it the predictive controllers touch (docs/simulator.md)
