name: tiny
duration_s: 0.3
leader:
  id: 1
  path: [{type: line, speed_m_s: 0.3, duration_s: 1}]
formation: {shape: column, ids: [1, 2], spacing_m: 0.9}
initial: {in_formation: {offset_m: 0.1}}
